# Grasp a penny from the plain table with the tendon gripper (paper Sec. V-C).
gripper: tendon
sensor: false
objects:
  - {kind: penny, x: 0.1156, y: 0.0656, yaw: 0.0}
robot: {x: 0.1156, y: 0.0656, height: 0.04, gripper: 0.05}
