"""``python -m wmr_tracking.sweep SWEEP.yaml --out DIR``."""

import sys

from wmr_tracking.sweep.cli import main

if __name__ == "__main__":
    sys.exit(main())
