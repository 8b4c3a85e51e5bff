"""Record and play rosbag2 bags (Jazzy's format) with rclpy and rosbags.

``storage`` and ``qos`` are pure I/O and conversions; ``recorder`` and ``player`` are the
rclpy nodes; ``cli`` holds the ``bag_record`` and ``bag_play`` front ends.
"""
