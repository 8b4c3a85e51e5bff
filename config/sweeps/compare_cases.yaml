# The README's comparison, Cases IV-V column: each controller pair from the start of the
# path under Cases IV-V's plant (Δf = 20, d(t) = 10·rand), 50 disturbance seeds:
# 6 × 50 = 300 runs of 114.9 s at 1 kHz. fcmac runs with Case V-sat's switches; the
# extra rows are the paper's Case IV (no robust term) and Case V-sgn switches.
name: compare_cases
scenario: case_V_sat
variants:                 # the README's comparison rows: kinematic + dynamic level
  fuzzy+fcmac: {}                                   # the paper's hierarchy (Case V-sat switches)
  fuzzy_signed+fcmac: {fuzzy.rule_table: signed}    # Δv < 0 allowed when the robot is ahead
  kanayama+fcmac: {fuzzy.controller: kanayama}
  kanayama+ctc: {fuzzy.controller: kanayama, fcmac.controller: ctc}
  kanayama+pi: {fuzzy.controller: kanayama, fcmac.controller: pi}
  none+fcmac: {fuzzy.controller: none}
  fuzzy+fcmac (Case IV): {fcmac.sigma_f: [0.0, 0.0], fcmac.robust: none}
  fuzzy+fcmac (Case V-sgn): {fcmac.sigma_f: [0.0, 0.0], fcmac.robust: sgn, fcmac.sigma_e: [0.0, 0.0]}
group_by: [variant]      # one summary row per controller pair
grid:
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39, 40, 41, 42, 43, 44, 45, 46, 47, 48, 49]
