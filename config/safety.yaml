# Safety envelope of the cell (robot base frame, metres, seconds, radians). Every motion command
# is checked against it before it reaches a driver (crates/motion: Envelope); commands outside it
# are refused with a reason. The executive loads this file (issue 4).
arm: ur5                       # ur5 (CB3 DH) or ur5e: the arm this envelope, the executive and the sim use
workspace:
  min: [-0.20, -0.70, 0.00]     # tool centre point box
  max: [ 0.90,  0.70, 0.90]
table_z: 0.0                   # table top
table_clearance: 0.03          # every joint and the flange stay this far above the table
tool_length: 0.15              # flange to fingertips (only the fingertips may come closer)
max_linear_speed: 0.25         # m/s, tool
max_joint_speed: 1.0           # rad/s, every joint
joint_limits:                  # radians, base to wrist 3
  - [-6.2832, 6.2832]
  - [-6.2832, 6.2832]
  - [-3.1416, 3.1416]
  - [-6.2832, 6.2832]
  - [-6.2832, 6.2832]
  - [-6.2832, 6.2832]
