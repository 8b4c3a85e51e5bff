"""Composition of the four cores: scenarios, the headless runner, launchers and bag tools."""
