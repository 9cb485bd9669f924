# Region profile: the waistband of trousers, shorts and skirts, segmented from depth by the
# learned U-Net (models/README.md). The same parameters as waistband.yaml, whose HSV segmenter
# needs the green paint of the simulated (or tagged) waistbands; this one sees the depth only.
region: waistband

segmenter:
  variant: onnx
  model: ../../models/waistband-mobilenetv2-240x320.onnx
  threads: 2

tag_colour: {h: [40, 80], s: [80, 255], v: [40, 255]}

clusterer:
  distance_threshold: 5.0

surface_variation:
  strategy: ours
  candidates: 80
  neighbourhood: 50
  voxel_size: 0.003
  outlier_radius: 0.010
  outlier_min_points: 11

pose:
  pre_grasp_offset: 0.05
