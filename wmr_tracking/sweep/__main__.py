"""``python -m wmr_tracking.sweep SWEEP.yaml --out DIR``."""

import sys

from wmr_tracking.sweep.cli import main

sys.exit(main())
