"""The ROS 2 wire layer, shared by the controller nodes and the bridge.

Topic names, QoS and the step-stamped message layouts (``topics``), the CDR
encoding of the messages (``cdr``: hand-written for the hot-path types,
rclpy's serializer for the rest), rclpy message construction (``messages``)
and the ros2msg schema texts for the recordings (``msgdefs``), the wait set
the lean loops take messages from (``waitset``), and the environment every
ROS 2 process runs in (``rosenv``).
"""
