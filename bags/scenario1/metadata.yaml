rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ipt_nav/world: |
      name: scenario1
      description: Room with boxes, bins and irregular obstacles, shadows and inter-reflections.
      size_m: [7.0, 6.0]
      floor:
        texture: terrazzo
        color: [0.62, 0.57, 0.5]
        scale_m: 1.2
        reflectance: 0.08
        specular: 0.3
        shininess: 0.4
        seed: 11
      walls:
        texture: plaster
        color: [0.82, 0.8, 0.74]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 12
        height_m: 1.2
      ambient: 0.4
      lights:
      - pos: [-1.0, 0.5, 2.8]
        dir: [0.0, 0.0, -1.0]
        diffuse: 0.55
        specular: 0.3
        shadows: true
        directional: false
      - pos: [1.8, -1.0, 2.8]
        dir: [0.0, 0.0, -1.0]
        diffuse: 0.45
        specular: 0.3
        shadows: true
        directional: false
      obstacles:
      - type: box
        pos: [-1.2, 0.25]
        size: [0.45, 0.4, 0.5]
        yaw_deg: 14.999999999999998
        texture: print
        color: [0.7, 0.55, 0.35]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 1
      - type: box
        pos: [0.6, 1.6]
        size: [0.6, 0.4, 0.35]
        yaw_deg: -29.999999999999996
        texture: print
        color: [0.5, 0.6, 0.7]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 2
      - type: cylinder
        pos: [0.2, -1.0]
        radius: 0.18
        height: 0.6
        texture: wood
        color: [0.45, 0.3, 0.2]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 3
      - type: irregular
        pos: [1.6, 0.2]
        radius: 0.35
        height: 0.55
        seed: 4
        yaw_deg: 0.0
        texture: print
        color: [0.6, 0.6, 0.5]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
      - type: irregular
        pos: [-0.5, -2.1]
        radius: 0.3
        height: 0.4
        seed: 5
        yaw_deg: 0.0
        texture: wood
        color: [0.5, 0.4, 0.3]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
      - type: box
        pos: [2.6, -1.9]
        size: [0.5, 0.5, 0.8]
        yaw_deg: 40.0
        texture: tiles
        color: [0.75, 0.75, 0.7]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 6
      - type: cylinder
        pos: [-2.3, 1.9]
        radius: 0.12
        height: 0.9
        texture: print
        color: [0.3, 0.5, 0.3]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 7
      - type: wall
        from: [2.3, 1.0]
        to: [2.3, 2.4]
        thickness: 0.1
        height: 1.0
        texture: print
        color: [0.6, 0.6, 0.65]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 8
      flat_items:
      - type: sheet
        pos: [-2.0, -0.1]
        size: [0.21, 0.297]
        yaw_deg: 20.0
        texture: plain
        color: [0.95, 0.95, 0.93]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 0
      - type: mat
        pos: [0.4, 0.3]
        size: [0.9, 0.6]
        yaw_deg: 0.0
        texture: tiles
        color: [0.35, 0.3, 0.45]
        scale_m: 1.0
        reflectance: 0.0
        specular: 0.2
        shininess: 0.3
        seed: 9
      robot:
        start: [-2.9, 0.0, 0.0]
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
