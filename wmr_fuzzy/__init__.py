"""The 84-rule fuzzy kinematic compensator (paper Sec. 3.1, Table 1)."""
