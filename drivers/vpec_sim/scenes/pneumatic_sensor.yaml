# Pneumatic (SoftGripping-style) gripper above the Sensel Morph.
gripper: pneumatic
sensor: true
robot: {height: 0.04, gripper: 0.03}
