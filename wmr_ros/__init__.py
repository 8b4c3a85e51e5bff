"""The rclpy plumbing the four nodes share: parameters, messages, QoS, guards, main loop.

Above wmr_common, below the cores' nodes: it knows no core.
"""
