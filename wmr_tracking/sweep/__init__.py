"""Sweeps: many runs of a scenario over a grid and seeded draws of dotted keys.

``spec`` (the sweep file and its runs), ``engine`` (running them: in process, local
workers, Dask), ``results`` (results.csv), ``summary`` (per-group statistics),
``figures`` (matplotlib) and ``cli`` (``python -m wmr_tracking.sweep``).
"""
