# How robust are Case III's tuned gains (config/scenarios/case_III_tuned.yaml, NOT the
# paper's; dynamic level alone)? Against the paper's gains, over the uncertainty Δf and
# the disturbance d(t) = amplitude·rand, 10 seeds each: 2 × 3 × 2 × 10 = 120 runs.
name: case_III_tuned
scenario: case_III_tuned
variants:
  tuned: {}
  paper: {fcmac.gains: [[200.0, 30.0], [200.0, 30.0]], fcmac.gamma_f: [60.0, 40.0]}
group_by: [variant, sim.delta_f, sim.disturbance_amplitude]
grid:
  sim.delta_f: [[10.0, 10.0], [20.0, 20.0], [30.0, 30.0]]
  sim.disturbance_amplitude: [0.0, 10.0]
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
