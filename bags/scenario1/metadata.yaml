rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ipt_nav/world: "name: scenario1\ndescription: Room with boxes, bins and irregular
      obstacles, shadows and inter-reflections.\nsize_m: [7.0, 6.0]\nfloor:\n  texture:
      terrazzo\n  color: [0.62, 0.57, 0.5]\n  scale_m: 1.2\n  reflectance: 0.08\n\
      \  specular: 0.3\n  shininess: 0.4\n  seed: 11\nwalls:\n  texture: plaster\n\
      \  color: [0.82, 0.8, 0.74]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 12\n  height_m: 1.2\nambient: 0.4\nlights:\n\
      - pos: [-1.0, 0.5, 2.8]\n  dir: [0.0, 0.0, -1.0]\n  diffuse: 0.55\n  specular:
      0.3\n  shadows: true\n  directional: false\n- pos: [1.8, -1.0, 2.8]\n  dir:
      [0.0, 0.0, -1.0]\n  diffuse: 0.45\n  specular: 0.3\n  shadows: true\n  directional:
      false\nobstacles:\n- type: box\n  pos: [-1.2, 0.25]\n  size: [0.45, 0.4, 0.5]\n\
      \  yaw_deg: 14.999999999999998\n  texture: print\n  color: [0.7, 0.55, 0.35]\n\
      \  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed:
      1\n- type: box\n  pos: [0.6, 1.6]\n  size: [0.6, 0.4, 0.35]\n  yaw_deg: -29.999999999999996\n\
      \  texture: print\n  color: [0.5, 0.6, 0.7]\n  scale_m: 1.0\n  reflectance:
      0.0\n  specular: 0.2\n  shininess: 0.3\n  seed: 2\n- type: cylinder\n  pos:
      [0.2, -1.0]\n  radius: 0.18\n  height: 0.6\n  texture: wood\n  color: [0.45,
      0.3, 0.2]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess:
      0.3\n  seed: 3\n- type: irregular\n  pos: [1.6, 0.2]\n  radius: 0.35\n  height:
      0.55\n  seed: 4\n  yaw_deg: 0.0\n  texture: print\n  color: [0.6, 0.6, 0.5]\n\
      \  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n- type:
      irregular\n  pos: [-0.5, -2.1]\n  radius: 0.3\n  height: 0.4\n  seed: 5\n  yaw_deg:
      0.0\n  texture: wood\n  color: [0.5, 0.4, 0.3]\n  scale_m: 1.0\n  reflectance:
      0.0\n  specular: 0.2\n  shininess: 0.3\n- type: box\n  pos: [2.6, -1.9]\n  size:
      [0.5, 0.5, 0.8]\n  yaw_deg: 40.0\n  texture: tiles\n  color: [0.75, 0.75, 0.7]\n\
      \  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed:
      6\n- type: cylinder\n  pos: [-2.3, 1.9]\n  radius: 0.12\n  height: 0.9\n  texture:
      print\n  color: [0.3, 0.5, 0.3]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 7\n- type: wall\n  from: [2.3, 1.0]\n  to: [2.3,
      2.4]\n  thickness: 0.1\n  height: 1.0\n  texture: print\n  color: [0.6, 0.6,
      0.65]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n\
      \  seed: 8\nflat_items:\n- type: sheet\n  pos: [-2.0, -0.1]\n  size: [0.21,
      0.297]\n  yaw_deg: 20.0\n  texture: plain\n  color: [0.95, 0.95, 0.93]\n  scale_m:
      1.0\n  reflectance: 0.0\n  specular: 0.2\n  shininess: 0.3\n  seed: 0\n- type:
      mat\n  pos: [0.4, 0.3]\n  size: [0.9, 0.6]\n  yaw_deg: 0.0\n  texture: tiles\n\
      \  color: [0.35, 0.3, 0.45]\n  scale_m: 1.0\n  reflectance: 0.0\n  specular:
      0.2\n  shininess: 0.3\n  seed: 9\nrobot:\n  start: [-2.9, 0.0, 0.0]\n"
  duration:
    nanoseconds: 10000000000
  files:
  - duration:
      nanoseconds: 10000000000
    message_count: 727
    path: scenario1.mcap
    starting_time:
      nanoseconds_since_epoch: 0
  message_count: 727
  relative_file_paths:
  - scenario1.mcap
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
