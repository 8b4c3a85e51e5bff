# A small example sweep (18 runs): Fig. 9 (a) over three disturbance seeds and three
# lateral offsets of the initial posture, each with two seeded draws of its x.
#   python -m wmr_tracking.sweep config/sweeps/example.yaml --out results/sweep_example
name: example
scenario: fig9_a
t_end: 115
grid:
  sim.disturbance_seed: [0, 1, 2]
  sim.initial_pose.1: [-0.5, 0.0, 0.5]
random:
  count: 2
  seed: 7
  uniform: {sim.initial_pose.0: [-8.5, -6.5]}
