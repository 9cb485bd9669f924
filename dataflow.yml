# The garment cell as a dora-rs 1.x dataflow: `dora run dataflow.yml` (or `dora up` +
# `dora start dataflow.yml`). Every garmentflow node is the one `garmentflow` binary.
#
# The camera is a real RealSense D435i through the `dora-pyrealsense` hub node
# (`pip install dora-pyrealsense`; it aligns depth to colour). The region profile and the camera
# model are chosen once, in the `&cell` environment below, and shared by every node.
# The executive, robot and gripper nodes join with the executive issue; `dataflow.replay.yml` is
# this graph with a recorded camera in place of the live one.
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
