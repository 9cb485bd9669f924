# The simulated cell (crates/sim): the scene MuJoCo runs and the virtual camera renders.
# Frames: the robot base frame, metres, z up (the same as config/safety.yaml and executive.yaml).
camera: ../../config/camera.yaml          # the virtual D435i: intrinsics and pose from the real camera's file
timestep: 0.008              # physics step, s (cloth is stable up to ~0.01 with implicitfast)
solver: newton                   # MuJoCo's solver: cg (4x faster here on cloth, docs/results.md) or newton
solver_iterations: 30        # most per step; it stops earlier once converged
fps: 15                      # camera frames per simulated second
safety: ../../config/safety.yaml          # the arm model, the table's height and the tool length (stated there once)
start_joints: [2.0, -1.3, 1.4, -1.67, -1.5708, 0.0]  # where the simulated arm is at the start (at home)
table:
  centre: [0.55, 0.0]        # the rectangle the camera sees
  size: [0.9, 1.3]
peg: ../../config/peg.yaml
gripper:
  finger_length: 0.05
  pad: [0.008, 0.022, 0.03]  # along the closing axis, across it, along the approach
  max_width: 0.085           # the fingers' stroke (executive.yaml's open_width must not exceed it)
  speed: 0.15                # m/s, fingers together
  friction: 1.5              # high-friction pads
region_relief: 0.01          # the collar band is drawn 1 cm proud of the cloth (a real collar's plies
                             # and stand; the flex is a zero-thickness sheet); physics unchanged
noise:                       # RealSense D435i error model: sigma = z^2 * subpixel / (fx * baseline)
  subpixel: 0.08
  baseline: 0.05
  edge_hole_step: 0.03       # a neighbour nearer by more than this hides the pixel (depth 0)
