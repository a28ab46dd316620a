# All 11 objects of the paper's Table II laid out on the plain table, plus two distractors.
gripper: tendon
sensor: false
objects:
  - {kind: washer, x: 0.02, y: 0.02}
  - {kind: small_green_pill, x: 0.06, y: 0.02}
  - {kind: large_pill, x: 0.10, y: 0.02}
  - {kind: microsd_card, x: 0.14, y: 0.02}
  - {kind: penny, x: 0.18, y: 0.02}
  - {kind: bottle_cap, x: 0.22, y: 0.03}
  - {kind: aa_battery, x: 0.03, y: 0.11}
  - {kind: binder_clip, x: 0.09, y: 0.11}
  - {kind: screw, x: 0.14, y: 0.11}
  - {kind: tape_roll, x: 0.20, y: 0.11}
  - {kind: cable_segment, x: 0.06, y: 0.065, yaw: 0.3}
  - {kind: distractor_block, x: -0.05, y: 0.03}
  - {kind: distractor_ball, x: 0.28, y: 0.12}
robot: {x: 0.1156, y: 0.0656, height: 0.06, gripper: 0.05}
