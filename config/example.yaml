# Every key of the skytrack config, with its default where it has one (docs/CONTRACT.md, "Config").
field: {length: 9.0, width: 6.0}            # metres
camera:
  image_topic: /camera/image_raw           # also read: <image_topic>/compressed (CompressedImage)
  info_topic: /camera/camera_info
  frame_id: ceiling_camera_optical         # the camera's optical frame on /tf_static
  # pose of the camera optical frame in the field frame (field_from_camera); quaternion x, y, z, w
  pose_in_field: {translation: [0.0, 0.0, 3.0], rotation: [1.0, 0.0, 0.0, 0.0]}
  # calibration_file: camera.yaml          # ROS camera_calibration YAML instead of camera_info messages
  undistort: {mode: points, alpha: 0.0}    # points: undistort detected points only; remap: rectify images
# Several cameras feeding one fusion: instead of `camera:`, a `cameras:` list, each entry the keys of
# `camera:` plus a `name` (image_topic, frame_id and name must differ between cameras), e.g.
# cameras:
#   - {name: left, image_topic: /camera_left/image_raw, info_topic: /camera_left/camera_info,
#      frame_id: ceiling_camera_left, pose_in_field: {translation: [-2.25, 0.0, 4.0], rotation: [1.0, 0.0, 0.0, 0.0]}}
#   - {name: right, image_topic: /camera_right/image_raw, info_topic: /camera_right/camera_info,
#      frame_id: ceiling_camera_right, pose_in_field: {translation: [2.25, 0.0, 4.0], rotation: [1.0, 0.0, 0.0, 0.0]}}
tags:
  family: tag25h9                          # tag16h5, tag25h9, tag36h11, tagStandard41h12, ...
  size: 0.176                              # black border edge, metres
  quad_decimate: 2.0
  quad_sigma: 0.0
  refine_edges: true
  decode_sharpening: 0.25
  nthreads: 1
  max_hamming: 1
  min_decision_margin: 40.0
  ids: []                                  # expected tags that are no robot's (published as tag25h9:<id>)
  reject_unconfigured_ids: false
  corner_sigma_px: 0.2                     # corner noise behind covariances and disambiguation
  normal_prior: {direction_in_field: [0.0, 0.0, 1.0], sigma_deg: 30.0}   # tags face up; null disables
  previous_pose_sigma_deg: 20.0
  refine_corners: true                     # re-fit the border edges at full resolution (sub-pixel corners)
  # the detector's keys above may instead go in a section with the backend's name (not both):
  # detector: {backend: apriltag3, quad_decimate: 2.0, ...}   # apriltag3: the AprilTag 3 C library
  # tracking: decimate-1 windows around predicted tags each frame, a whole-frame scan every
  # full_scan_interval frames (also read as full_frame_interval, the name balls: uses) (sooner after a lost track) on a second thread, whose result is used
  # exactly scan_lag_frames frames later (waiting for it if needed), so output does not depend on load;
  # in replay the frame after a lost track waits for a scan of itself (live: never waits)
  tracking: {enabled: false, full_scan_interval: 10, window_margin_px: 24.0, scan_lag_frames: 3}
robots:
  - {name: robot_1, tag_id: 0}
  - name: robot_2
    tag_id: 5
    size: 0.16                             # overrides tags.size for this tag
    tag_to_robot: {translation: [0.0, 0.0, -0.05], rotation: [0.0, 0.0, 0.0, 1.0]}   # tag_from_robot: the robot frame in the tag frame (that key is read too)
  - name: goalie                           # several tags, pose solved jointly from all visible corners
    tags:
      - {id: 7, tag_to_robot: {translation: [0.0, 0.05, -0.6], rotation: [0.0, 0.0, 0.0, 1.0]}}
      - {id: 8, tag_to_robot: {translation: [0.0, -0.05, -0.6], rotation: [0.0, 0.0, 0.0, 1.0]}}
balls:
  radius: 0.07
  enabled: true
  # model: path to an ONNX file; default is the bundled model
  full_frame_interval: 8                   # whole-frame search every N frames (worker thread); crops around tracks every frame
pipeline:
  queue_depth: 4                           # frames waiting at each stage's input (1..64); bounds memory
fusion:
  join_tolerance_s: 0.0                    # stamps this close (s) are one moment; half a frame period for unsynchronised cameras
  camera_timeout_s: 0.5                    # live: publish without a camera lagging this far (s) behind another
  ball_gate_m: 0.3                         # balls of different cameras closer than this are one ball
  ball_keep_s: 1.0                         # a fused ball_<n> is forgotten after this long unseen
  # per-robot constant-velocity smoothing, causal; off by default (ground truth must not lag)
  smoothing: {enabled: false, acceleration_sigma: 3.0, angular_acceleration_sigma: 10.0, reset_after_s: 0.5}
