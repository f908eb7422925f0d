rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ipt_nav/world: |
      name: scenario3
      description: Dim room with a strongly reflective floor, white walls and plain lockers.
      size_m: [7.0, 4.5]
      floor:
        texture: tiles
        color: [0.72, 0.72, 0.7]
        scale_m: 1.2
        reflectance: 0.35
        specular: 0.9
        shininess: 0.9
        seed: 31
      walls:
        texture: plain
        color: [0.95, 0.95, 0.93]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
        height_m: 2.0
      ambient: 0.1
      lights:
      - pos: [0.5, 0.0, 2.6]
        dir: [0.0, 0.0, -1.0]
        diffuse: 0.3
        specular: 0.8
        shadows: true
        directional: false
      obstacles:
      - type: box
        pos: [-0.5, 1.95]
        size: [0.5, 0.45, 1.8]
        yaw_deg: 0.0
        texture: plain
        color: [0.75, 0.76, 0.78]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.6
        shininess: 0.3
        seed: 0
      - type: box
        pos: [0.02, 1.95]
        size: [0.5, 0.45, 1.8]
        yaw_deg: 0.0
        texture: plain
        color: [0.75, 0.76, 0.78]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.6
        shininess: 0.3
        seed: 0
      - type: box
        pos: [0.54, 1.95]
        size: [0.5, 0.45, 1.8]
        yaw_deg: 0.0
        texture: plain
        color: [0.75, 0.76, 0.78]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.6
        shininess: 0.3
        seed: 0
      - type: box
        pos: [2.9, -1.5]
        size: [0.5, 0.45, 1.8]
        yaw_deg: 90.0
        texture: plain
        color: [0.7, 0.7, 0.72]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.6
        shininess: 0.3
        seed: 0
      - type: box
        pos: [-0.8, -0.4]
        size: [0.45, 0.45, 0.45]
        yaw_deg: 25.0
        texture: plain
        color: [0.93, 0.93, 0.9]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: cylinder
        pos: [1.6, 0.5]
        radius: 0.15
        height: 0.7
        texture: plain
        color: [0.2, 0.2, 0.22]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.8
        shininess: 0.3
        seed: 0
      - type: irregular
        pos: [1.0, -1.4]
        radius: 0.3
        height: 0.45
        seed: 32
        yaw_deg: 0.0
        texture: wood
        color: [0.45, 0.35, 0.25]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
      flat_items:
      - type: sheet
        pos: [-1.9, 0.4]
        size: [0.21, 0.297]
        yaw_deg: 5.0
        texture: plain
        color: [0.95, 0.95, 0.93]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      robot:
        start: [-2.9, 0.0, 0.0]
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
