# Fig. 9 with Case III's tuned FCMAC gains (NOT the paper's: config/scenarios/case_III_tuned.yaml)
# against the paper's, full hierarchy, from compare_fig9's 20 initial postures × 10 seeds:
# 2 × 20 × 10 = 400 runs.
name: fig9_tuned
scenario: fig9_a
variants:
  paper: {}
  case_III_tuned: {fcmac.gains: [[34.83128599708212, 259.379531373131], [11.610230066406345, 269.2295964972491]], fcmac.gamma_f: [25252.802639964528, 92246.41629059413]}
group_by: [variant]
grid:
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
random:                   # the 20 initial postures, the same for every pair and seed
  count: 20
  seed: 9
  uniform:
    sim.initial_pose.0: [-17.5, -7.5]   # x_r(0) [m]: Fig. 9's two postures are the ends
    sim.initial_pose.1: [-3.0, 3.0]     # y_r(0) [m]
    sim.initial_pose.2: [0.607, 1.607]  # θ(0) [rad]: the path's heading ± 0.5
