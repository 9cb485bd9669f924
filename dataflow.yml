# The garment cell as a dora-rs 1.x dataflow: `dora run dataflow.yml` (or `dora up` +
# `dora start dataflow.yml`). Every garmentflow node is the one `garmentflow` binary.
#
# The camera is a real RealSense D435i through the `dora-pyrealsense` hub node
# (`pip install dora-pyrealsense`; it aligns depth to colour). The region profile and the camera
# model are chosen once, in the `&cell` environment below, and shared by every node.
# The executive runs the behaviour tree (config/executive.yaml names it); the robot node drives
# the UR arm over URScript + RTDE (config/robot.yaml), the gripper node the stepper gripper over
# its serial line (config/gripper.yaml). `dataflow.replay.yml` is the perception part of this
# graph with a recorded camera in place of the live one.
nodes:
  - id: camera
    build: pip install dora-pyrealsense
    path: dora-pyrealsense
    inputs:
      tick: dora/timer/millis/66
    outputs:
      - image
      - depth
    env:
      IMAGE_WIDTH: 640
      IMAGE_HEIGHT: 480
      ENCODING: rgb8

  # The peg camera: a second D435i behind the peg, for the hang check (operators/hang-check).
  - id: peg-camera
    build: pip install dora-pyrealsense
    path: dora-pyrealsense
    inputs:
      tick: dora/timer/millis/200
    outputs:
      - depth
    env:
      DEVICE_SERIAL: "000000000000"   # the peg camera's serial number (rs-enumerate-devices)
      IMAGE_WIDTH: 424
      IMAGE_HEIGHT: 240

  - id: segmenter
    build: cargo build --release -p garmentflow
    path: target/release/garmentflow
    args: node segmenter
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env: &cell
      GARMENTFLOW_PROFILE: config/regions/collar.yaml
      GARMENTFLOW_CAMERA: config/camera.yaml
    inputs:
      image: {source: camera/image, queue_size: 1}
      depth: {source: camera/depth, queue_size: 1}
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
      depth: {source: camera/depth, queue_size: 4}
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
      depth: {source: peg-camera/depth, queue_size: 1}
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
      robot_state: {source: robot/state, queue_size: 1}
      gripper_state: {source: gripper/state, queue_size: 1}
      hang: {source: hang-check/hang, queue_size: 1}
    outputs:
      - robot_command
      - gripper_command
      - status

  - id: robot
    path: target/release/garmentflow
    args: node robot
    env:
      GARMENTFLOW_ROBOT: config/robot.yaml
    inputs:
      tick: dora/timer/millis/20
      command: {source: executive/robot_command, queue_size: 16}
    outputs:
      - state

  - id: gripper
    path: target/release/garmentflow
    args: node gripper
    env:
      GARMENTFLOW_GRIPPER: config/gripper.yaml
    inputs:
      tick: dora/timer/millis/50
      command: {source: executive/gripper_command, queue_size: 16}
    outputs:
      - state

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
      depth: {source: camera/depth, queue_size: 4}
      image: {source: camera/image, queue_size: 4}
      mask: {source: segmenter/mask, queue_size: 4}
      region: {source: clusterer/region, queue_size: 4}
      skeleton: {source: skeletoniser/skeleton, queue_size: 4}
      centre: {source: skeletoniser/centre, queue_size: 4}
      cloud: {source: surface-variation/cloud, queue_size: 4}
      grasp_pose: {source: pose/grasp_pose, queue_size: 2}
      robot_state: {source: robot/state, queue_size: 4}
      gripper_state: {source: gripper/state, queue_size: 4}
      status: {source: executive/status, queue_size: 8}
