# Region profile: the waistband of trousers. A waistband is a long, closed band: more
# candidates around the centre cover its width, and a green tag keeps it apart from blue collars.
region: waistband

segmenter:
  variant: hsv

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
