"""Pure helpers every layer shares: config checks, field docs, conversions, JSON documents.

The bottom layer: it imports nothing of this project, nor rclpy.
"""
