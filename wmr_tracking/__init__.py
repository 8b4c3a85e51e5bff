"""Above the cores: scenarios, headless runs, sweeps, tuning, the launcher and bag tools.

The launcher runs the nodes as processes, or loads them by name to compose them in one.
"""
