# The garment cell in simulation: `dora run dataflow.sim.yml` (or `dora up` + `dora start`).
# The same graph as dataflow.yml with one `sim` node (crates/sim: MuJoCo cloth, a virtual D435i,
# the UR5's kinematics and a parallel gripper, laid out by config/sim.yaml) in place of the
# camera, robot and gripper nodes; tests/dataflows.rs checks that everything else is the same.
# GARMENTFLOW_SCENARIO picks the scene (fd, cr1 ... cr4), GARMENTFLOW_SEED its seed, and
# GARMENTFLOW_GARMENT (optional) one catalogue garment (TS, S1 ... D2; trousers, shorts, skirt)
# or a comma-separated pool the scene's garments are drawn from (TS,trousers: a mixed pile).
nodes:
  - id: sim
    path: target/release/garmentflow
    args: node sim
    env:
      GARMENTFLOW_SIM: config/sim.yaml
      GARMENTFLOW_EXECUTIVE: config/executive.yaml
      GARMENTFLOW_SCENARIO: fd
      GARMENTFLOW_SEED: 1
    inputs:
      tick: dora/timer/millis/20      # each tick advances the physics by 20 ms
      robot_command: {source: executive/robot_command, queue_size: 16}
      gripper_command: {source: executive/gripper_command, queue_size: 16}
    outputs:
      - image
      - depth
      - peg_depth
      - robot_state
      - gripper_state
      - outcome
      - garment

  - id: segmenter
    build: cargo build --release -p garmentflow
    path: target/release/garmentflow
    args: node segmenter
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env: &cell
      # The learned U-Net, trained on this cell's frames, segments the collar from depth alone
      # (models/README.md); config/regions/collar.yaml thresholds the painted collar instead.
      # Several profiles, comma-separated (config/regions/collar-learned.yaml,config/regions/
      # waistband-learned.yaml), make the cell choose the region per frame: the segmenter sends
      # the region it finds most of, and the later stages follow the region each frame names.
      GARMENTFLOW_PROFILE: config/regions/collar-learned.yaml
      GARMENTFLOW_CAMERA: config/camera.yaml
    inputs:
      image: {source: sim/image, queue_size: 1}
      depth: {source: sim/depth, queue_size: 1}
    outputs:
      - mask

  - id: clusterer
    path: target/release/garmentflow
    args: node clusterer
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env: *cell
    inputs:
      mask: {source: segmenter/mask, queue_size: 2}
    outputs:
      - region

  - id: skeletoniser
    path: target/release/garmentflow
    args: node skeletoniser
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env: *cell
    inputs:
      region: {source: clusterer/region, queue_size: 2}
    outputs:
      - centre
      - skeleton

  - id: surface-variation
    path: target/release/garmentflow
    args: node surface-variation
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env: *cell
    inputs:
      depth: {source: sim/depth, queue_size: 4}
      region: {source: clusterer/region, queue_size: 4}
      centre: {source: skeletoniser/centre, queue_size: 4}
    outputs:
      - grasp_region
      - cloud

  - id: pose
    path: target/release/garmentflow
    args: node pose
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env: *cell
    inputs:
      grasp_region: {source: surface-variation/grasp_region, queue_size: 2}
    outputs:
      - grasp_pose

  # After the release the tree asks whether the garment is on the peg (IsHanging): this node
  # looks for cloth around the rod in every frame of the peg camera (config/peg_camera.yaml, a
  # second D435i behind the peg; config/hang_check.yaml names the peg).
  - id: hang-check
    path: target/release/garmentflow
    args: node hang-check
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env:
      GARMENTFLOW_CAMERA: config/peg_camera.yaml
      GARMENTFLOW_HANG_CHECK: config/hang_check.yaml
    inputs:
      depth: {source: sim/peg_depth, queue_size: 1}
    outputs:
      - hang

  - id: executive
    path: target/release/garmentflow
    args: node executive
    env:
      GARMENTFLOW_EXECUTIVE: config/executive.yaml
      GARMENTFLOW_TREE_LOG: out/tree.db3    # every transition, for Groot2 (BT.CPP's SQLite log + out/tree.btlog)
    inputs:
      tick: dora/timer/millis/50      # config/executive.yaml: tick_hz 20
      grasp_pose: {source: pose/grasp_pose, queue_size: 1}
      robot_state: {source: sim/robot_state, queue_size: 1}
      gripper_state: {source: sim/gripper_state, queue_size: 1}
      hang: {source: hang-check/hang, queue_size: 1}
    outputs:
      - robot_command
      - gripper_command
      - status

  # The visual log (crates/viz): out/cell.rrd, open it with `rerun out/cell.rrd`; set
  # GARMENTFLOW_VIZ to rerun+http://127.0.0.1:9876/proxy to watch live in a running viewer.
  - id: viz
    path: target/release/garmentflow
    args: node viz
    env:
      GARMENTFLOW_CAMERA: config/camera.yaml
      GARMENTFLOW_ROBOT: config/robot.yaml
      GARMENTFLOW_VIZ: out/cell.rrd
      GARMENTFLOW_VIZ_FORCE: true      # each run's log replaces the last one's (the tree log keeps every run)
      GARMENTFLOW_VIZ_EVERY: 3         # images of every 3rd frame the perception used (1: all)
    inputs:
      depth: {source: sim/depth, queue_size: 4}
      image: {source: sim/image, queue_size: 4}
      mask: {source: segmenter/mask, queue_size: 4}
      region: {source: clusterer/region, queue_size: 4}
      skeleton: {source: skeletoniser/skeleton, queue_size: 4}
      centre: {source: skeletoniser/centre, queue_size: 4}
      cloud: {source: surface-variation/cloud, queue_size: 4}
      grasp_pose: {source: pose/grasp_pose, queue_size: 2}
      robot_state: {source: sim/robot_state, queue_size: 4}
      gripper_state: {source: sim/gripper_state, queue_size: 4}
      status: {source: executive/status, queue_size: 8}
      outcome: {source: sim/outcome, queue_size: 8}
      garment: {source: sim/garment, queue_size: 2}
