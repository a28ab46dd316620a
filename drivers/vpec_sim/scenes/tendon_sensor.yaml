# Tendon-actuated (Stretch Compliant) gripper above the Sensel Morph, the paper's capture setup.
gripper: tendon
sensor: true
lighting: both
robot: {height: 0.04, gripper: 0.04}
