# The simulated cell (crates/sim): the scene MuJoCo runs and the virtual camera renders.
# Frames: the robot base frame, metres, z up (the same as config/safety.yaml and executive.yaml).
camera: camera.yaml          # the virtual D435i: intrinsics and pose from the real camera's file
timestep: 0.008              # physics step, s (cloth is stable up to ~0.01 with implicitfast)
solver: cg                   # MuJoCo's solver: cg (about 3x less work than newton on cloth here) or newton
solver_iterations: 100       # most per step (stops earlier once converged): at 30 CG shifts outcomes (results/checks)
fps: 15                      # camera frames per simulated second
peg_camera:                  # a second D435i behind the peg: what the hang check looks through
  camera: peg_camera.yaml
  fps: 5                     # frames per simulated second (the check needs no more)
safety: safety.yaml          # the arm model, the table's height and the tool length (stated there once)
start_joints: [2.0, -1.3, 1.4, -1.67, -1.5708, 0.0]  # where the simulated arm is at the start (at home)
table:
  centre: [0.55, 0.0]        # the rectangle the camera sees
  size: [0.9, 1.3]
landing:                     # a scene counts only if every garment's region comes to rest (at its centroid)
  min_radius: 0.25           # on the table above and this far (m, horizontally) from the arm's base axis:
  max_radius: 0.65           # the ring where the UR5 (its IK) reaches every approach within 35° of vertical
  max_drops: 20              # 3 cm above the table and the 0.4 m lift straight above; a garment landing elsewhere is dropped again
peg: peg.yaml                # the post and the rod garments are hung on (stated once, there)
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
