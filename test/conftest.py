"""Test-session environment: DDS on localhost, a domain of our own, checked fields."""

from __future__ import annotations

import os
import sys

# Every ROS participant this test session makes, in-process or in a child, stays on
# this machine and in a domain no other session on the machine is likely to use.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_PYTHON_CHECK_FIELDS"] = "1"
os.environ.setdefault("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
