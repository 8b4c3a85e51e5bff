#!/usr/bin/env python3
"""Launch the wmr_tracking graph for a scenario (plain Python; see wmr_tracking.launcher)."""

# First, before rclpy is imported: SIGINT and SIGTERM only ask the launcher to stop.
from wmr_common.signals import run_entry_point

if __name__ == "__main__":
    run_entry_point("wmr_tracking.launcher")
