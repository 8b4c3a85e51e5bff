"""The yardstick every benchmark prints beside its figure: the headless loop's steps/s.

It is ``bench/bench_core.py``'s measure (fig9_a's full hierarchy at 1 kHz, one core),
taken in the same run as the figure, with the 1-minute load average. A reader on another
machine runs ``bench_core.py`` there and scales the figure by the ratio of the two.
"""

from __future__ import annotations

import os

from wmr_tracking.composition import load_scenario
from wmr_tracking.headless import run


def headless_steps_per_s(t_end: float = 5.0, scenario: str = "fig9_a") -> float:
    """Steps per second of the headless loop over ``t_end`` [s] of ``scenario``."""
    log = run(load_scenario(scenario), t_end=t_end)
    return float(log.steps / log.wall_s)


def yardstick(t_end: float = 5.0) -> str:
    """``yardstick: the headless loop N steps/s (load L)``, measured now."""
    rate = headless_steps_per_s(t_end)
    return f"yardstick: the headless loop {rate:,.0f} steps/s (load {os.getloadavg()[0]:.2f})"
