"""What every layer shares: config and scenario files, checks, conversions, CDR, signals.

The bottom layer: it imports nothing else of this project, nor rclpy.
"""
