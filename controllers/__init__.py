"""ROS 2 damping-controller nodes (one process per FACTS device) and their launcher."""
