# The peg camera: a second RealSense D435i (depth at 424x240) behind the peg, level with it,
# looking back at the rod along -y, so that the hang check sees cloth hanging from the rod (the
# table camera above the table cannot: the rod lies outside its view). ROS camera-calibration
# format plus garmentflow's depth_scale and extrinsics, as config/camera.yaml.
# Replace the intrinsics with your unit's and the extrinsics with its calibration.
image_width: 424
image_height: 240
camera_name: d435i_peg_depth
camera_matrix:
  rows: 3
  cols: 3
  data: [213.0, 0.0, 212.0, 0.0, 213.0, 120.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
depth_scale: 0.001
extrinsics:
  # 0.63 m behind the rod (beyond the far edge of the table and the arm's workspace), 0.22 m up
  translation: [-0.05, 0.95, 0.22]
  # camera +Z (viewing direction) along base -y, image down along base -z, image right along -x
  rotation_xyzw: [0.0, 0.70710678, -0.70710678, 0.0]
