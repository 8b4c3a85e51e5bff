# compare_cases on the MuJoCo plant (sim.plant: mujoco, μ = 1): each controller pair from
# the start of the path under Cases IV-V's Δf = 20 and d(t) = 10·rand (case_V_sat's),
# compare_cases's 50 disturbance seeds, the plan's 114.9 s a run: 8 × 50 = 400 runs.
# mujoco_cases_nominal is the same without Δf and d(t).
name: mujoco_cases
scenario: case_V_sat
variants:
  fuzzy+fcmac: {}
  fuzzy_signed+fcmac: {fuzzy.rule_table: signed}
  kanayama+fcmac: {fuzzy.controller: kanayama}
  kanayama+ctc: {fuzzy.controller: kanayama, fcmac.controller: ctc}
  kanayama+pi: {fuzzy.controller: kanayama, fcmac.controller: pi}
  none+fcmac: {fuzzy.controller: none}
  fuzzy+fcmac (Case IV): {fcmac.sigma_f: [0.0, 0.0], fcmac.robust: none}
  fuzzy+fcmac (Case V-sgn): {fcmac.sigma_f: [0.0, 0.0], fcmac.robust: sgn, fcmac.sigma_e: [0.0, 0.0]}
group_by: [variant]
grid:
  sim.plant: [mujoco]
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19,
                         20, 21, 22, 23, 24, 25, 26, 27, 28, 29, 30, 31, 32, 33, 34, 35, 36, 37, 38, 39,
                         40, 41, 42, 43, 44, 45, 46, 47, 48, 49]
