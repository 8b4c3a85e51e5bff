# compare_cases' pairs on the MuJoCo plant (sim.plant: mujoco, μ = 1) from the start of
# the path with Δf = d(t) = 0 (the seed is then irrelevant: one run a pair), the plan's
# 114.9 s a run: 8 runs. mujoco_cases is the same under Cases IV-V's Δf and d(t).
name: mujoco_cases_nominal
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
  sim.delta_f: [[0.0, 0.0]]
  sim.disturbance_amplitude: [0.0]
