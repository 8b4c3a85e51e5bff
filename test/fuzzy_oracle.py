"""The fuzzy compensator's rule base rebuilt in a second library (simpful), as an oracle.

Imported by ``test/test_fuzzy.py`` and ``bench/bench_fuzzy.py``. Every input set of a
loaded ``FuzzyConfig`` becomes a simpful ``TriangleFuzzySet`` or ``TrapezoidFuzzySet``
(an infinite shoulder point is replaced by ``±SHOULDER``, far outside the sampled
domains), every Table 1 cell becomes two Sugeno rules (one per output, since simpful's
Sugeno rules have one consequent each) and every output set a crisp singleton.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import simpful as sf
from numpy.typing import NDArray

from wmr_fuzzy.compensator import INPUTS, OUTPUTS, FuzzyConfig

SAMPLE_DOMAINS: Mapping[str, tuple[float, float]] = {
    "de": (0.0, 30.0),
    "vartheta_e": (-math.pi, math.pi),
    "theta_e": (-math.pi, math.pi),
}
"""Where the oracle is sampled: the input domains, with de cut at 30 m."""

SHOULDER = 1.0e3
"""Stand-in for an infinite shoulder point: far beyond every sampled domain."""


def finite_points(points: tuple[float, ...]) -> tuple[float, ...]:
    """The set's points with ±inf replaced by ±SHOULDER."""
    return tuple(p if math.isfinite(p) else math.copysign(SHOULDER, p) for p in points)


def crisp_name(output: str, set_name: str) -> str:
    """simpful's crisp values share one namespace: prefix them with their output."""
    return f"{output}_{set_name}"


def rule_strings(config: FuzzyConfig) -> list[str]:
    """The 84 cells of Table 1 as 168 simpful rule strings (one per output)."""
    rules: list[str] = []
    de_sets, vt_sets, th_sets = (tuple(config.inputs[v]) for v in INPUTS)
    for th in th_sets:
        for vt in vt_sets:
            for de in de_sets:
                cell = config.consequents(th, vt, de)
                antecedent = f"(de IS {de}) AND (vartheta_e IS {vt}) AND (theta_e IS {th})"
                for output, set_name in zip(OUTPUTS, cell, strict=True):
                    consequent = f"({output} IS {crisp_name(output, set_name)})"
                    rules.append(f"IF {antecedent} THEN {consequent}")
    return rules


def build_simpful(config: FuzzyConfig) -> Any:
    """A simpful ``FuzzySystem`` (Sugeno) evaluating the same rule base as ``config``.

    The t-norm is the config's ``and_operator``: product (simpful's ``AND_PRODUCT``)
    or min (simpful's default AND).
    """
    operators = ["AND_PRODUCT"] if config.and_operator == "product" else None
    system = sf.FuzzySystem(operators=operators, show_banner=False, verbose=False)
    with contextlib.redirect_stdout(io.StringIO()):  # "Detected Sugeno model type"
        _populate(system, config)
    return system


def _populate(system: Any, config: FuzzyConfig) -> None:
    for variable in INPUTS:
        fuzzy_sets = []
        for name, points in config.inputs[variable].items():
            pts = finite_points(points)
            if len(pts) == 3:
                fuzzy_sets.append(sf.TriangleFuzzySet(*pts, term=name))
            else:
                fuzzy_sets.append(sf.TrapezoidFuzzySet(*pts, term=name))
        system.add_linguistic_variable(
            variable,
            sf.LinguisticVariable(fuzzy_sets, universe_of_discourse=list(SAMPLE_DOMAINS[variable])),
        )
    for output in OUTPUTS:
        for name, value in config.outputs[output].items():
            system.set_crisp_output_value(crisp_name(output, name), value)
    system.add_rules(rule_strings(config))


def simpful_infer(system: Any, de: float, vartheta_e: float, theta_e: float) -> tuple[float, float]:
    """(Δv, Δw) from simpful's Sugeno inference."""
    system.set_variable("de", de)
    system.set_variable("vartheta_e", vartheta_e)
    system.set_variable("theta_e", theta_e)
    result = system.Sugeno_inference(["dv", "dw"], ignore_warnings=True)
    return float(result["dv"]), float(result["dw"])


def sample_inputs(rng: np.random.Generator, n: int) -> NDArray[np.float64]:
    """``n`` rows (de, vartheta_e, theta_e) uniform over ``SAMPLE_DOMAINS``."""
    low = np.array([SAMPLE_DOMAINS[v][0] for v in INPUTS])
    high = np.array([SAMPLE_DOMAINS[v][1] for v in INPUTS])
    out: NDArray[np.float64] = rng.uniform(low, high, size=(n, len(INPUTS)))
    return out


def breakpoints(config: FuzzyConfig, variable: str, ends: bool = True) -> list[float]:
    """The finite points of the variable's sets in its sampled domain, and its two ends."""
    low, high = SAMPLE_DOMAINS[variable]
    points = {p for pts in config.inputs[variable].values() for p in pts if math.isfinite(p)}
    if ends:
        points |= {low, high}
    return sorted(p for p in points if low <= p <= high)
