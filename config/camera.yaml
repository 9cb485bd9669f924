# RealSense D435i depth stream at 640x480, mounted above the table looking straight down.
# ROS camera-calibration format, plus garmentflow's depth_scale and extrinsics.
# Replace the intrinsics with your unit's (rs-enumerate-devices -c) and the extrinsics with your
# hand-eye calibration: the camera's pose in the robot base frame, p_base = R * p_cam + t.
image_width: 640
image_height: 480
camera_name: d435i_depth
camera_matrix:
  rows: 3
  cols: 3
  data: [384.0, 0.0, 320.0, 0.0, 384.0, 236.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
# metres per raw depth unit (D4xx default: 1 mm)
depth_scale: 0.001
extrinsics:
  # 0.5 m in front of the robot base, 0.75 m above it
  translation: [0.5, 0.0, 0.75]
  # 180 degrees about X: the camera's +Z (viewing direction) points down, -Z of the base
  rotation_xyzw: [1.0, 0.0, 0.0, 0.0]
