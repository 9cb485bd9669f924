# The perception part of dataflow.yml with a recorded camera: the replay node plays
# tests/recordings/scenes once (`dora run dataflow.replay.yml`). Apart from the camera node and
# the camera model of the recording, its nodes must stay identical to dataflow.yml's
# (tests/dataflows.rs checks this); the executive, robot and gripper need a cell and are left out.
nodes:
  - id: camera
    build: cargo build --release -p garmentflow
    path: target/release/garmentflow
    args: node camera --frames tests/recordings/scenes
    env:
      GARMENTFLOW_PROFILE: config/regions/collar.yaml
      GARMENTFLOW_CAMERA: tests/recordings/scenes/camera.yaml
    inputs:
      tick: dora/timer/millis/66
    outputs:
      - image
      - depth

  - id: segmenter
    path: target/release/garmentflow
    args: node segmenter
    restart_policy: on-failure   # a crashed stage is restarted; the cell keeps going
    max_restarts: 5
    env: &cell
      GARMENTFLOW_PROFILE: config/regions/collar.yaml
      GARMENTFLOW_CAMERA: tests/recordings/scenes/camera.yaml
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
