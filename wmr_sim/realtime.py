"""What a realtime sim applies at a tick, and the run's timing figures. No rclpy.

At the tick that integrates [t_k, t_{k+1}) the sim holds the newest answer it has,
the torque the controller computed for the state at t_j (j <= k): its lag is k - j
steps. Headless, fig9_a tracks with a constant lag of up to 30 ms and diverges from
40 ms on, at 100 Hz and at 200 Hz alike, so the lag is bounded: an answer more than
``max_lag_steps`` behind is not applied; the sim waits (sim time stands still, the
tick is counted), and only after ``torque_timeout`` s of wall time without any newer
answer (the controller is gone) does it step on with zero torque.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from enum import Enum


class TickAction(Enum):
    """What the sim does at one realtime tick."""

    APPLY = "apply"  # integrate one step with the held answer
    WAIT = "wait"  # the answer is too old: do not step, wait for a newer one
    ZERO = "zero"  # no usable answer for torque_timeout: integrate with zero torque


def max_lag_steps(max_lag_s: float, period_ns: int) -> int:
    """``max_lag_s`` [s] as whole control periods (rounded down)."""
    return math.floor(max_lag_s * 1e9 / period_ns + 1e-9)


def tick_action(lag: int, max_lag: int, answer_age_s: float, torque_timeout_s: float) -> TickAction:
    """The action for a held answer ``lag`` steps behind, received ``answer_age_s`` s ago."""
    if lag <= max_lag:
        return TickAction.APPLY
    if answer_age_s > torque_timeout_s:
        return TickAction.ZERO
    return TickAction.WAIT


@dataclass
class RealtimeStats:
    """Counts of one realtime run: the lag of every step, waits, zero steps, late ticks."""

    period_ns: int
    lags: Counter[int] = field(default_factory=Counter)
    waits: int = 0
    zero_steps: int = 0
    late_ticks: int = 0  # ticks that came more than 1.5 periods after the previous one
    max_tick_gap_s: float = 0.0
    first_wall: float | None = None
    last_wall: float = 0.0

    def tick(self, wall: float, action: TickAction, lag: int) -> None:
        """Count one tick at monotonic wall time ``wall`` [s]."""
        if self.first_wall is not None:
            gap = wall - self.last_wall
            self.max_tick_gap_s = max(self.max_tick_gap_s, gap)
            if gap > 1.5 * self.period_ns / 1e9:
                self.late_ticks += 1
        else:
            self.first_wall = wall
        self.last_wall = wall
        if action is TickAction.APPLY:
            self.lags[lag] += 1
        elif action is TickAction.WAIT:
            self.waits += 1
        else:
            self.zero_steps += 1

    @property
    def steps(self) -> int:
        """Steps integrated (with an answer or with zero torque)."""
        return sum(self.lags.values()) + self.zero_steps

    def summary(self) -> str:
        """One log line: lag histogram, waits, zero steps, late ticks, sim against wall time."""
        wall = self.last_wall - self.first_wall if self.first_wall is not None else 0.0
        sim = self.steps * self.period_ns / 1e9
        lags = ", ".join(f"{lag}: {n}" for lag, n in sorted(self.lags.items()))
        ratio = f"{sim / wall:.4f}" if wall > 0 else "n/a"
        return (
            f"realtime: {self.steps} steps; answer lag [steps]: {{{lags}}}; "
            f"{self.waits} ticks waited for the controller, {self.zero_steps} steps with zero "
            f"torque; {self.late_ticks} late ticks (max gap {1e3 * self.max_tick_gap_s:.1f} ms); "
            f"sim time {sim:.3f} s in {wall:.3f} s of wall time (ratio {ratio})"
        )
