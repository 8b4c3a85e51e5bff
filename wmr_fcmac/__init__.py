"""The adaptive fuzzy-CMAC dynamic controller (paper Sec. 3.2)."""
