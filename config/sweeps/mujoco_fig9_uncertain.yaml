# compare_fig9 on the MuJoCo plant (sim.plant: mujoco, μ = 1) with the paper's uncertainty
# and disturbance on top (fig9_a's Δf = 20, d(t) = 10·rand, applied as the hinge torques
# B⁻¹·M·(Δf + d), docs/mujoco.md): the six pairs from compare_fig9's 20 initial postures
# and its 10 disturbance seeds, the plan's 114.9 s a run: 6 × 20 × 10 = 1,200 runs (a
# run the plant loses ends there, as an error row).
name: mujoco_fig9_uncertain
scenario: fig9_a
variants:
  fuzzy+fcmac: {}
  fuzzy_signed+fcmac: {fuzzy.rule_table: signed}
  kanayama+fcmac: {fuzzy.controller: kanayama}
  kanayama+ctc: {fuzzy.controller: kanayama, fcmac.controller: ctc}
  kanayama+pi: {fuzzy.controller: kanayama, fcmac.controller: pi}
  none+fcmac: {fuzzy.controller: none}
group_by: [variant]
grid:
  sim.plant: [mujoco]
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
random:                   # the 20 initial postures of compare_fig9
  count: 20
  seed: 9
  uniform:
    sim.initial_pose.0: [-17.5, -7.5]
    sim.initial_pose.1: [-3.0, 3.0]
    sim.initial_pose.2: [0.607, 1.607]
