"""``python -m wmr_tracking.tune``: the command line of ``wmr_tracking.tune.cli``."""

# First, before numpy or Optuna is imported: SIGINT and SIGTERM only ask it to stop.
from wmr_common.signals import run_entry_point

run_entry_point("wmr_tracking.tune.cli")
