"""The kinematic baselines beside the fuzzy compensator: Kanayama's law and none.

Kanayama, Kimura, Miyazaki and Noguchi, "A stable tracking control method for an
autonomous mobile robot", ICRA 1990: from the body-frame posture error (x_e, y_e, θ_e)
of eq. 12,

    v_c = v_d cos θ_e + K_x x_e,   ω_c = ω_d + v_d (K_y y_e + K_θ sin θ_e),

Lyapunov-stable for K_x, K_y, K_θ > 0. "none" is u_c = u_d. Pure Python.
"""

from __future__ import annotations

import math

KINEMATIC_CONTROLLERS = ("fuzzy", "kanayama", "none")
"""The kinematic level's controllers (``FuzzyConfig.controller``)."""

RULE_TABLES = ("table1", "signed")
"""The fuzzy rule tables: the paper's Table 1, or config/fuzzy_signed.yaml's."""


def kanayama(
    x_e: float,
    y_e: float,
    theta_e: float,
    v_d: float,
    w_d: float,
    gains: tuple[float, float, float],
) -> tuple[float, float]:
    """(v_c [m/s], ω_c [rad/s]) of Kanayama's law; gains (K_x [1/s], K_y [1/m²], K_θ [1/m])."""
    k_x, k_y, k_theta = gains
    v_c = v_d * math.cos(theta_e) + k_x * x_e
    w_c = w_d + v_d * (k_y * y_e + k_theta * math.sin(theta_e))
    return v_c, w_c
