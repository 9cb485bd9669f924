image_width: 640
image_height: 480
camera_name: d435i_depth
camera_matrix: {rows: 3, cols: 3, data: [384.0, 0.0, 320.0, 0.0, 384.0, 236.0, 0.0, 0.0, 1.0]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0.0, 0.0, 0.0, 0.0, 0.0]}
depth_scale: 0.001
extrinsics: {translation: [0.5, -0.254779163986, 0.75], rotation_xyzw: [-0.984807753012, 0.0, 0.0, 0.173648177667]}
