"""Gain tuning with Optuna: a tune file (spec), its study (study), the command line (cli).

``python -m wmr_tracking.tune TUNE.yaml --trials N`` (the executable ``tune``).
"""
