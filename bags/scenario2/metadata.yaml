rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ipt_nav/world: |
      name: scenario2
      description: Corridor with a granulated specular floor, columns, walls and specularities.
      size_m: [14.0, 2.8]
      floor:
        texture: terrazzo
        color: [0.55, 0.52, 0.48]
        scale_m: 0.5
        reflectance: 0.12
        specular: 0.8
        shininess: 0.8
        seed: 21
      walls:
        texture: plaster
        color: [0.78, 0.76, 0.7]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.4
        shininess: 0.3
        seed: 26
        height_m: 2.0
      ambient: 0.35
      lights:
      - pos: [-4.5, 0.0, 2.5]
        dir: [0.0, 0.0, -1.0]
        diffuse: 0.4
        specular: 0.6
        shadows: true
        directional: false
      - pos: [0.0, 0.0, 2.5]
        dir: [0.0, 0.0, -1.0]
        diffuse: 0.4
        specular: 0.6
        shadows: false
        directional: false
      - pos: [4.5, 0.0, 2.5]
        dir: [0.0, 0.0, -1.0]
        diffuse: 0.4
        specular: 0.6
        shadows: false
        directional: false
      obstacles:
      - type: box
        pos: [-3.0, 1.22]
        size: [0.35, 0.35, 2.0]
        yaw_deg: 0.0
        texture: plain
        color: [0.7, 0.68, 0.62]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: box
        pos: [-3.0, -1.22]
        size: [0.35, 0.35, 2.0]
        yaw_deg: 0.0
        texture: plain
        color: [0.7, 0.68, 0.62]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: box
        pos: [1.0, 1.22]
        size: [0.35, 0.35, 2.0]
        yaw_deg: 0.0
        texture: plain
        color: [0.7, 0.68, 0.62]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: box
        pos: [1.0, -1.22]
        size: [0.35, 0.35, 2.0]
        yaw_deg: 0.0
        texture: plain
        color: [0.7, 0.68, 0.62]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: box
        pos: [5.0, 1.22]
        size: [0.35, 0.35, 2.0]
        yaw_deg: 0.0
        texture: plain
        color: [0.7, 0.68, 0.62]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: box
        pos: [5.0, -1.22]
        size: [0.35, 0.35, 2.0]
        yaw_deg: 0.0
        texture: plain
        color: [0.7, 0.68, 0.62]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: cylinder
        pos: [-4.3, 0.45]
        radius: 0.2
        height: 0.7
        texture: print
        color: [0.3, 0.45, 0.6]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 22
      - type: box
        pos: [-1.2, -0.5]
        size: [0.5, 0.4, 0.45]
        yaw_deg: 10.0
        texture: print
        color: [0.7, 0.55, 0.35]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 23
      - type: irregular
        pos: [2.8, 0.55]
        radius: 0.3
        height: 0.5
        seed: 24
        yaw_deg: 0.0
        texture: wood
        color: [0.5, 0.38, 0.28]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
      - type: wall
        from: [6.2, -1.28]
        to: [6.2, -0.3]
        thickness: 0.12
        height: 1.2
        texture: plain
        color: [0.8, 0.78, 0.72]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      flat_items:
      - type: sheet
        pos: [-5.2, -0.2]
        size: [0.21, 0.297]
        yaw_deg: 70.0
        texture: plain
        color: [0.95, 0.95, 0.93]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: mat
        pos: [0.0, 0.0]
        size: [1.2, 0.8]
        yaw_deg: 0.0
        texture: tiles
        color: [0.3, 0.35, 0.3]
        scale_m: 0.6
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 25
      robot:
        start: [-6.4, 0.0, 0.0]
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
