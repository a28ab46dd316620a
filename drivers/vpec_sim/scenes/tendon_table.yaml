# Tendon gripper above a plain table (no sensor), as in the paper's robot experiments.
gripper: tendon
sensor: false
table: {color: [0.86, 0.86, 0.84], texture: noise}
robot: {height: 0.04, gripper: 0.04}
