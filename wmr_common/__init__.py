"""Pure helpers every layer shares: config checks, field docs, unit and angle conversions.

The bottom layer: it imports nothing of this project, nor rclpy.
"""
