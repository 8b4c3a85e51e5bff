"""Above the cores: scenarios, headless runs, sweeps, tuning, the launcher and bag tools.

The launcher and the bag tools run the nodes as processes, never import them.
"""
