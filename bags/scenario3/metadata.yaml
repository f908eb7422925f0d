rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ipt_nav/world: "name: scenario3\ndescription: Dim room with a strongly reflective
      floor, white walls and plain lockers.\nsize_m: [7.0, 4.5]\nfloor:\n  texture:
      tiles\n  color: [0.72, 0.72, 0.7]\n  scale_m: 1.2\n  reflectance: 0.35\n  specular:
      0.9\n  shininess: 0.9\n  seed: 31\nwalls:\n  texture: plain\n  color: [0.95,
      0.95, 0.93]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess:
      0.3\n  seed: 0\n  height_m: 2.0\nambient: 0.1\nlights:\n- pos: [0.5, 0.0, 2.6]\n\
      \  dir: [0.0, 0.0, -1.0]\n  diffuse: 0.3\n  specular: 0.8\n  shadows: true\n\
      \  directional: false\nobstacles:\n- type: box\n  pos: [-0.5, 1.95]\n  size:
      [0.5, 0.45, 1.8]\n  yaw_deg: 0.0\n  texture: plain\n  color: [0.75, 0.76, 0.78]\n\
      \  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.6\n  shininess: 0.3\n  seed:
      0\n- type: box\n  pos: [0.02, 1.95]\n  size: [0.5, 0.45, 1.8]\n  yaw_deg: 0.0\n\
      \  texture: plain\n  color: [0.75, 0.76, 0.78]\n  scale_m: 1.0\n  reflectance:
      0.0\n  specular: 0.6\n  shininess: 0.3\n  seed: 0\n- type: box\n  pos: [0.54,
      1.95]\n  size: [0.5, 0.45, 1.8]\n  yaw_deg: 0.0\n  texture: plain\n  color:
      [0.75, 0.76, 0.78]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.6\n  shininess:
      0.3\n  seed: 0\n- type: box\n  pos: [2.9, -1.5]\n  size: [0.5, 0.45, 1.8]\n\
      \  yaw_deg: 90.0\n  texture: plain\n  color: [0.7, 0.7, 0.72]\n  scale_m: 1.0\n\
      \  reflectance: 0.0\n  specular: 0.6\n  shininess: 0.3\n  seed: 0\n- type: box\n\
      \  pos: [-0.8, -0.4]\n  size: [0.45, 0.45, 0.45]\n  yaw_deg: 25.0\n  texture:
      plain\n  color: [0.93, 0.93, 0.9]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 0\n- type: cylinder\n  pos: [1.6, 0.5]\n  radius:
      0.15\n  height: 0.7\n  texture: plain\n  color: [0.2, 0.2, 0.22]\n  scale_m:
      1.0\n  reflectance: 0.0\n  specular: 0.8\n  shininess: 0.3\n  seed: 0\n- type:
      irregular\n  pos: [1.0, -1.4]\n  radius: 0.3\n  height: 0.45\n  seed: 32\n \
      \ yaw_deg: 0.0\n  texture: wood\n  color: [0.45, 0.35, 0.25]\n  scale_m: 1.0\n\
      \  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\nflat_items:\n- type:
      sheet\n  pos: [-1.9, 0.4]\n  size: [0.21, 0.297]\n  yaw_deg: 5.0\n  texture:
      plain\n  color: [0.95, 0.95, 0.93]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 0\nrobot:\n  start: [-2.9, 0.0, 0.0]\n"
  duration:
    nanoseconds: 10000000000
  files:
  - duration:
      nanoseconds: 10000000000
    message_count: 727
    path: scenario3.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 727
  relative_file_paths:
  - scenario3.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 0
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 201
    topic_metadata:
      name: /clock
      offered_qos_profiles: []
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  - message_count: 201
    topic_metadata:
      name: /odom
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 201
    topic_metadata:
      name: /ground_truth/pose
      offered_qos_profiles: []
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 31
    topic_metadata:
      name: /camera/image_raw
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 31
    topic_metadata:
      name: /camera/camera_info
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/CameraInfo
      type_description_hash: 
        RIHS01_b3dfd68ff46c9d56c80fd3bd4ed22c7a4ddce8c8348f2f59c299e73118e7e275
  - message_count: 31
    topic_metadata:
      name: /ground_truth/labels
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 31
    topic_metadata:
      name: /ground_truth/depth
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: 
        RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  version: 9
