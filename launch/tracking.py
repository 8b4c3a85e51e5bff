#!/usr/bin/env python3
"""Launch the wmr_tracking graph for a scenario (plain Python; see wmr_tracking.launcher)."""

import sys

from wmr_tracking.launcher import main

if __name__ == "__main__":
    sys.exit(main())
