# skytrack config for the synthetic scene 'thesis', camera 'ceiling_camera' (written by skytrack synth)
field:
  length: 5.48
  width: 3.94
camera:
  image_topic: /camera/image_raw
  info_topic: /camera/camera_info
  frame_id: ceiling_camera_optical
  pose_in_field:
    translation:
    - 0.0
    - 0.0
    - 3.37
    rotation:
    - 1.0
    - 0.0
    - 0.0
    - 0.0
  undistort:
    mode: points
    alpha: 0.0
tags:
  family: tag25h9
  size: 0.1369
  quad_decimate: 2.0
  quad_sigma: 0.0
  refine_edges: true
  decode_sharpening: 0.25
  nthreads: 1
  max_hamming: 1
  min_decision_margin: 40.0
  ids: []
  reject_unconfigured_ids: false
  corner_sigma_px: 0.2
  normal_prior:
    direction_in_field:
    - 0.0
    - 0.0
    - 1.0
    sigma_deg: 30.0
  previous_pose_sigma_deg: 20.0
  tracking:
    enabled: false
    full_scan_interval: 10
    window_margin_px: 24.0
robots:
- name: robot_1
  tag_id: 0
  tag_to_robot:
    translation:
    - 0.0
    - 0.0
    - -0.5567381182607475
    rotation:
    - 0.0
    - 0.0
    - 0.7071067811865475
    - 0.7071067811865476
- name: robot_2
  tag_id: 1
  tag_to_robot:
    translation:
    - 0.0
    - 0.0
    - -0.5527835136268393
    rotation:
    - 0.0
    - 0.0
    - 0.7071067811865475
    - 0.7071067811865476
- name: robot_3
  tag_id: 2
  tag_to_robot:
    translation:
    - 0.0
    - 0.0
    - -0.5794668872450612
    rotation:
    - 0.0
    - 0.0
    - 0.7071067811865475
    - 0.7071067811865476
- name: robot_4
  tag_id: 3
  tag_to_robot:
    translation:
    - 0.0
    - 0.0
    - -0.6389990600391054
    rotation:
    - 0.0
    - 0.0
    - 0.7071067811865475
    - 0.7071067811865476
balls:
  radius: 0.0725
