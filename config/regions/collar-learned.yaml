# Region profile: a shirt's collar, segmented from depth by the learned U-Net (models/README.md).
# Every stage reads its variant and parameters from here; switch regions by pointing the
# dataflow's GARMENTFLOW_PROFILE at another file (see dataflow.yml).
region: collar

segmenter:
  # hsv: threshold the RGB image by tag_colour (garments with a blue-painted collar, the paper's
  # data set-up); mask-files: precomputed masks, `dir: <folder of <frame_id>.png>`;
  # onnx: the learned U-Net from training/, `model: <file.onnx>` (its .json beside it), `threads: 2`.
  variant: onnx
  model: ../../models/collar-mobilenetv2-240x320.onnx
  threads: 2

# OpenCV 8-bit HSV (H 0-179): the blue paint of the paper's collars.
tag_colour: {h: [100, 130], s: [80, 255], v: [40, 255]}

clusterer:
  distance_threshold: 5.0      # pixels; single linkage

surface_variation:
  strategy: ours               # ours | only-centering | only-surface-variation | centroid
  seed: 0                      # only-centering's draw
  candidates: 50               # N nearest the skeleton centre
  neighbourhood: 50            # n neighbours per point
  voxel_size: 0.003            # metres
  outlier_radius: 0.010        # metres
  outlier_min_points: 11       # itself included

pose:
  pre_grasp_offset: 0.05       # metres back along the approach
