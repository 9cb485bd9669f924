# The executive: the behaviour tree that grasps a garment by its region and hangs it on the peg.
# Every value below reaches the tree as a blackboard entry of the same name (see the tree file).
# Poses are the fingertips' in the robot base frame, written as UR does: [x, y, z, rx, ry, rz]
# (metres, rotation vector in radians; [pi, 0, 0] points the tool straight down).
# Paths are relative to this file.
tree: ../behaviors/trees/hang_garment.xml
safety: safety.yaml           # the envelope every motion is checked against
tick_hz: 20                   # tree ticks per second
attempts: 3                   # perceive ... lift-check tries before giving up
task_attempts: 2              # whole tasks: after a fall off the peg or out of the fingers, start again
home_joints: [2.0, -1.3, 1.4, -1.67, -1.5708, 0.0]   # tool down, beside the table, out of the camera's view
# The peg (config/sim.yaml: a 7 cm rod along x at y 0.32, 0.40 m up, x -0.30 … 0.20): the
# garment is carried to the waypoint in front of the rod and held still, across the rod
# hook_clearance above the hook, then lowered onto the hook on the far side, so that it drapes
# over the rod.
waypoint: [0.08, 0.26, 0.58, 3.14159, 0.0, 0.0]     # in front of the peg
hook: [0.08, 0.40, 0.34, 3.14159, 0.0, 0.0]         # where the garment is released, beyond the rod
hook_clearance: 0.24          # metres above the hook the garment crosses the rod
pre_grasp_offset: 0.05        # metres back along the approach (paper: 50 mm)
insert_depth: 0.02            # metres past the perceived point along the approach (stops at the table)
lift_height: 0.4              # metres the garment is lifted before the check (paper: 0.4 m)
speeds:
  joint: 0.8                  # rad/s, free moves
  insert: 0.05                # m/s, pre-grasp to grasp
  carry: 0.15                 # m/s, lifting and moving onto the hook
gripper:
  open_width: 0.085           # metres
  force: 40                   # newtons
  held_min_width: 0.002       # fingers closer than this hold nothing
  carry_min_width: 0.0005     # during the carry: fingers (almost) shut have let the garment go (held
                              # cloth settles in the pads below held_min_width, 1.8 mm seen)
lift_check:
  slip_radius: 0.10           # a region seen this close to the grasp point after the lift has slipped
perception:
  max_misses: 10              # frames in a row without a region before an attempt fails
timeouts:
  perception_ms: 10000
  motion_ms: 30000
motion:
  joint_tolerance: 0.01       # rad: a motion has arrived
  line_step: 0.005            # metres between checked samples of a straight line
  max_joint_jump: 0.2         # rad between samples: more is a discontinuity (branch flip)
hang_check:                   # after the release, with the arm home: is the garment on the peg?
  settle_ms: 6000             # wait this long first, the arm at home: a garment can creep off for seconds
                              # (two of Table III's fell 1.9 and 3.6 s after a 1.5 s wait)
  held_ms: 6000               # seen hanging this long without a break (the hang-check node counts from
                              # the carry): unbroken through the whole wait
  max_age_ms: 2000            # a reading older than this is none (a stalled camera or node): 10 peg-camera
                              # frames; under dora the simulated cell runs slower than real time
