"""The prototype that chose numba for the batched loop: numpy over a batch axis vs numba.

    python bench/bench_batch_choice.py [--runs N] [--steps S]

Both compute the same part of a control step, the 12 normalized receptive fields
(eqs. 14-18) and an RK4 plant step of fig9_a's model, for N runs: numpy with the runs on
a leading axis (S steps), numba as a compiled per-run loop on one core (``fastmath``
off). Prints nanoseconds per run-step of each, and how often numpy's exp and sin differ
from CPython's ``math`` (libm), which the batched loop must reproduce.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

import numpy as np
from numba import njit
from numpy.typing import NDArray

from wmr_sim.dynamics import RobotModel
from wmr_tracking.composition import load_scenario

Array = NDArray[np.float64]
MEANS = np.array([-1.0, 5.0, -5.0, 1.0, -3.0, 3.0])


def numpy_steps(state: Array, k: tuple[float, ...], h: float, steps: int) -> Array:
    """``steps`` steps of fields + RK4 for every run (rows of ``state``: x, y, θ, φ̇1, θ̇)."""
    a, b, _, f2a, f2b, f4a, f4b, *_ = k
    x, y, th, w1, w2 = (state[:, i].copy() for i in range(5))
    for _ in range(steps):
        ea = np.exp(-((w1[:, None] - MEANS[None, :]) ** 2))
        eb = np.exp(-((w2[:, None] - MEANS[None, :]) ** 2))
        raw = np.concatenate(
            [ea[:, 2 * m + i, None] * eb[:, 2 * m : 2 * m + 2] for m in range(3) for i in range(2)],
            axis=1,
        )
        phi = raw / raw.sum(axis=1)[:, None]
        u = 1e-3 * phi.sum(axis=1)
        k1 = (w1, w2, th)
        for c in (0.5, 0.5, 1.0, 0.0):
            q1, q2, qt = k1
            v = a * q1 + b * q2
            dx, dy = v * np.cos(qt), v * np.sin(qt)
            d1 = q2 * (f2a * q1 + f2b * q2) + u
            d2 = q2 * (f4a * q1 + f4b * q2) + u
            x = x + h * dx
            y = y + h * dy
            k1 = (w1 + c * h * d1, w2 + c * h * d2, th + c * h * q2)
        w1, w2, th = k1
    return np.column_stack([x, y, th, w1, w2])


@njit(cache=True)
def numba_steps(state: Array, k: Array, h: float, steps: int) -> Array:
    """The same arithmetic as ``numpy_steps``, one run at a time."""
    a, b, f2a, f2b, f4a, f4b = k[0], k[1], k[3], k[4], k[5], k[6]
    out = state.copy()
    raw = np.empty(12)
    for r in range(state.shape[0]):
        x, y, th, w1, w2 = state[r, 0], state[r, 1], state[r, 2], state[r, 3], state[r, 4]
        for _ in range(steps):
            for m in range(3):
                for i in range(2):
                    ea = math.exp(-((w1 - MEANS[2 * m + i]) ** 2))
                    for j in range(2):
                        raw[4 * m + 2 * i + j] = ea * math.exp(-((w2 - MEANS[2 * m + j]) ** 2))
            total = 0.0
            for q in range(12):
                total += raw[q]
            u = 0.0
            for q in range(12):
                u += raw[q] / total
            u *= 1e-3
            q1, q2, qt = w1, w2, th
            for c in (0.5, 0.5, 1.0, 0.0):
                v = a * q1 + b * q2
                x += h * v * math.cos(qt)
                y += h * v * math.sin(qt)
                d1 = q2 * (f2a * q1 + f2b * q2) + u
                d2 = q2 * (f4a * q1 + f4b * q2) + u
                q1, q2, qt = w1 + c * h * d1, w2 + c * h * d2, th + c * h * q2
            w1, w2, th = q1, q2, qt
        out[r, 0], out[r, 1], out[r, 2], out[r, 3], out[r, 4] = x, y, th, w1, w2
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    if args.runs < 1 or args.steps < 1:
        print("bench_batch_choice: --runs and --steps must be >= 1", file=sys.stderr)
        return 2
    k = tuple(RobotModel.from_config(load_scenario("fig9_a").robot).coefficients)
    rng = np.random.default_rng(0)
    state = np.column_stack([rng.uniform(-1.0, 1.0, args.runs) for _ in range(5)])
    print(f"load average at start: {os.getloadavg()[0]:.2f}")
    numba_steps(state[:1], np.array(k), 1e-3, 1)
    t0 = time.perf_counter()
    numpy_steps(state, k, 1e-3, args.steps)
    t_np = time.perf_counter() - t0
    t0 = time.perf_counter()
    numba_steps(state, np.array(k), 1e-3, args.steps)
    t_nb = time.perf_counter() - t0
    per = args.runs * args.steps
    print(f"numpy, batch axis of {args.runs}: {t_np / per * 1e9:6.0f} ns per run-step")
    print(f"numba, per-run loop, one core: {t_nb / per * 1e9:6.0f} ns per run-step")
    x = rng.uniform(-30.0, 5.0, 200_000)
    exp_diff = np.count_nonzero(np.exp(x) != np.array([math.exp(v) for v in x.tolist()]))
    sin_diff = np.count_nonzero(np.sin(x) != np.array([math.sin(v) for v in x.tolist()]))
    print(
        f"numpy vs math on {x.size:,} samples: exp differs in {exp_diff / x.size:.1%}, "
        f"sin in {sin_diff / x.size:.1%}"
    )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
