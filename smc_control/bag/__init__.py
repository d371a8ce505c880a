"""
The bag contract: rosbag2 MCAP bags shared by offline and ROS runs.

| topic                     | type                                 |
|---------------------------|--------------------------------------|
| /joint_states             | sensor_msgs/msg/JointState           |
| /reference                | trajectory_msgs/msg/JointTrajectory  |
| /<controller>/commands    | std_msgs/msg/Float64MultiArray       |
| /<controller>/state       | std_msgs/msg/Float64MultiArray       |
| /clock                    | rosgraph_msgs/msg/Clock              |
| /<plant>/active_controller| std_msgs/msg/String                  |
| /run_config               | std_msgs/msg/String (YAML)           |

Log time is simulation time in nanoseconds.  ``writer`` creates bags from an
offline run, ``reader`` turns any bag carrying these topics into arrays.
"""
