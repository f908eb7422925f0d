rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ipt_nav/world: "name: scenario2\ndescription: Corridor with a granulated specular
      floor, columns, walls and specularities.\nsize_m: [14.0, 2.8]\nfloor:\n  texture:
      terrazzo\n  color: [0.55, 0.52, 0.48]\n  scale_m: 0.5\n  reflectance: 0.12\n\
      \  specular: 0.8\n  shininess: 0.8\n  seed: 21\nwalls:\n  texture: plaster\n\
      \  color: [0.78, 0.76, 0.7]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.4\n  shininess: 0.3\n  seed: 26\n  height_m: 2.0\nambient: 0.35\nlights:\n\
      - pos: [-4.5, 0.0, 2.5]\n  dir: [0.0, 0.0, -1.0]\n  diffuse: 0.4\n  specular:
      0.6\n  shadows: true\n  directional: false\n- pos: [0.0, 0.0, 2.5]\n  dir: [0.0,
      0.0, -1.0]\n  diffuse: 0.4\n  specular: 0.6\n  shadows: false\n  directional:
      false\n- pos: [4.5, 0.0, 2.5]\n  dir: [0.0, 0.0, -1.0]\n  diffuse: 0.4\n  specular:
      0.6\n  shadows: false\n  directional: false\nobstacles:\n- type: box\n  pos:
      [-3.0, 1.22]\n  size: [0.35, 0.35, 2.0]\n  yaw_deg: 0.0\n  texture: plain\n\
      \  color: [0.7, 0.68, 0.62]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 0\n- type: box\n  pos: [-3.0, -1.22]\n  size:
      [0.35, 0.35, 2.0]\n  yaw_deg: 0.0\n  texture: plain\n  color: [0.7, 0.68, 0.62]\n\
      \  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed:
      0\n- type: box\n  pos: [1.0, 1.22]\n  size: [0.35, 0.35, 2.0]\n  yaw_deg: 0.0\n\
      \  texture: plain\n  color: [0.7, 0.68, 0.62]\n  scale_m: 1.0\n  reflectance:
      0.0\n  specular: 0.2\n  shininess: 0.3\n  seed: 0\n- type: box\n  pos: [1.0,
      -1.22]\n  size: [0.35, 0.35, 2.0]\n  yaw_deg: 0.0\n  texture: plain\n  color:
      [0.7, 0.68, 0.62]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess:
      0.3\n  seed: 0\n- type: box\n  pos: [5.0, 1.22]\n  size: [0.35, 0.35, 2.0]\n\
      \  yaw_deg: 0.0\n  texture: plain\n  color: [0.7, 0.68, 0.62]\n  scale_m: 1.0\n\
      \  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed: 0\n- type: box\n\
      \  pos: [5.0, -1.22]\n  size: [0.35, 0.35, 2.0]\n  yaw_deg: 0.0\n  texture:
      plain\n  color: [0.7, 0.68, 0.62]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 0\n- type: cylinder\n  pos: [-4.3, 0.45]\n  radius:
      0.2\n  height: 0.7\n  texture: print\n  color: [0.3, 0.45, 0.6]\n  scale_m:
      1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed: 22\n- type:
      box\n  pos: [-1.2, -0.5]\n  size: [0.5, 0.4, 0.45]\n  yaw_deg: 10.0\n  texture:
      print\n  color: [0.7, 0.55, 0.35]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 23\n- type: irregular\n  pos: [2.8, 0.55]\n \
      \ radius: 0.3\n  height: 0.5\n  seed: 24\n  yaw_deg: 0.0\n  texture: wood\n\
      \  color: [0.5, 0.38, 0.28]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n- type: wall\n  from: [6.2, -1.28]\n  to: [6.2, -0.3]\n\
      \  thickness: 0.12\n  height: 1.2\n  texture: plain\n  color: [0.8, 0.78, 0.72]\n\
      \  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed:
      0\nflat_items:\n- type: sheet\n  pos: [-5.2, -0.2]\n  size: [0.21, 0.297]\n\
      \  yaw_deg: 70.0\n  texture: plain\n  color: [0.95, 0.95, 0.93]\n  scale_m:
      1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed: 0\n- type:
      mat\n  pos: [0.0, 0.0]\n  size: [1.2, 0.8]\n  yaw_deg: 0.0\n  texture: tiles\n\
      \  color: [0.3, 0.35, 0.3]\n  scale_m: 0.6\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 25\nrobot:\n  start: [-6.4, 0.0, 0.0]\n"
  duration:
    nanoseconds: 10000000000
  files:
  - duration:
      nanoseconds: 10000000000
    message_count: 727
    path: scenario2.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 727
  relative_file_paths:
  - scenario2.mcap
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
