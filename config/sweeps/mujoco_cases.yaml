# compare_cases on the MuJoCo plant (sim.plant: mujoco, μ = 1): each controller pair from
# the start of the path under Cases IV-V's Δf = 20 and d(t) = 10·rand (case_V_sat's), 10
# disturbance seeds (compare_cases has 50: the full size is 400 runs of 114.9 s), 30 s a
# run: 8 × 10 = 80 runs. mujoco_cases_nominal is the same without Δf and d(t).
name: mujoco_cases
scenario: case_V_sat
t_end: 30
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
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
