rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 3000000000
  files:
  - duration:
      nanoseconds: 3000000000
    message_count: 4207
    path: station_keeping_simbot_ros2_mcap.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000500000
  message_count: 4207
  relative_file_paths:
  - station_keeping_simbot_ros2_mcap.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1700000000000500000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 601
    topic_metadata:
      name: /imu/data
      offered_qos_profiles: []
      serialization_format: cdr
      type: sensor_msgs/msg/Imu
      type_description_hash: 
        RIHS01_7d9a00ff131080897a5ec7e26e315954b8eae3353c3f995c55faf71574000b5b
  - message_count: 601
    topic_metadata:
      name: /ballbot/mouse
      offered_qos_profiles: []
      serialization_format: cdr
      type: ballbot_msgs/msg/MouseCounts
      type_description_hash: 
        RIHS01_10f434de1d09a4e6625b8b6d1d8e1c120778d56c5975027f5b9595d05757f437
  - message_count: 601
    topic_metadata:
      name: /ballbot/torque_cmd
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 601
    topic_metadata:
      name: /ballbot/push
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/WrenchStamped
      type_description_hash: 
        RIHS01_8dc3deaf06b2ab281f9f9a742a8961c328ca7cec16e3fd6586d3a5c83fa78f77
  - message_count: 601
    topic_metadata:
      name: /ballbot/lean_ref
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 601
    topic_metadata:
      name: /ballbot/position_ref
      offered_qos_profiles: []
      serialization_format: cdr
      type: geometry_msgs/msg/Vector3Stamped
      type_description_hash: 
        RIHS01_d4829622288cbb443886e7ea94ea5671a3b1be6bab4ad04224432a65f7d7887a
  - message_count: 601
    topic_metadata:
      name: /ballbot/truth
      offered_qos_profiles: []
      serialization_format: cdr
      type: ballbot_msgs/msg/Truth
      type_description_hash: 
        RIHS01_14cf78afee8a47f71975d6ac1d939901cbdcaa6b9d9cb8447ad3b3f4d12d7729
  version: 9
