"""Trajectory planner core: a curvature-constrained cubic B-spline path and its speed profile."""
