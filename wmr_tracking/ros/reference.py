"""The reference as a node holds it: rebuilt from each accepted ``plan`` message.

When the control period is known, the reference is tabulated once on the control grid
t_k = k·period (the same vectorized evaluation as the headless runner), so a control
step looks its reference up instead of evaluating splines.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from nav_msgs.msg import Path
from rclpy.impl.rcutils_logger import RcutilsLogger

from wmr_planner.reference import Reference, RefPoint
from wmr_planner.spline import PlannerConfig
from wmr_planner.untimed import is_untimed, time_untimed
from wmr_tracking.ros import msgs


class PlanHolder:
    """Keeps the last valid reference; a bad Path is logged and the old one kept.

    With ``timing`` (the planner's speed limits) and ``now_ns`` (the node's clock), a
    Path whose poses are all stamped alike (Nav2's planner_server publishes such
    untimed paths) is timed with the planner's speed profile from its arrival time.
    """

    def __init__(
        self,
        logger: RcutilsLogger,
        period_ns: int | None = None,
        timing: PlannerConfig | None = None,
        now_ns: Callable[[], int] | None = None,
    ) -> None:
        self.logger = logger
        self.period_ns = period_ns
        self.timing = timing
        self.now_ns = now_ns
        self.reference: Reference | None = None
        self.plans_received = 0
        self.untimed_received = 0
        self._table: list[RefPoint] = []

    def on_plan(self, msg: Path) -> None:
        """Subscription callback for ``plan``."""
        timing, now_ns = self.timing, self.now_ns
        arrival: int | None = None
        try:
            plan = msgs.path_to_plan(msg, timing is not None and now_ns is not None)
            if timing is not None and now_ns is not None and is_untimed(plan.t_ns):
                arrival = now_ns()
                plan = time_untimed(plan, timing, arrival)
            reference = plan.reference()
        except ValueError as err:
            keep = "keeping the previous plan" if self.reference else "no plan yet"
            self.logger.error(f"rejected plan: {err}; {keep}")
            return
        if arrival is not None:
            self.untimed_received += 1
            self.logger.info(
                f"timed an untimed plan of {len(msg.poses)} poses from its arrival at "
                f"t = {arrival / 1e9:.3f} s"
            )
        replaced = self.reference is not None
        self.reference = reference
        self.plans_received += 1
        self._table = self._tabulate(reference)
        self.logger.info(
            f"{'replaced the' if replaced else 'got a'} plan: {len(msg.poses)} poses, "
            f"t = {reference.t0:.3f} … {reference.t1:.3f} s"
        )

    def _tabulate(self, reference: Reference) -> list[RefPoint]:
        if not self.period_ns:
            return []
        count = int(reference.t1 * 1e9) // self.period_ns + 2
        grid = (np.arange(count, dtype=np.int64) * self.period_ns) / 1e9
        return reference.points(grid)

    def at(self, ns: int) -> RefPoint | None:
        """The reference at ``ns``, or None without a plan."""
        if self.reference is None:
            return None
        if self.period_ns and ns % self.period_ns == 0:
            k = ns // self.period_ns
            if 0 <= k < len(self._table):
                return self._table[k]
        return self.reference.points(ns / 1e9)[0]
