# Pneumatic gripper above a plain table.
gripper: pneumatic
sensor: false
robot: {height: 0.04, gripper: 0.03}
