# The README's controller pairs on the MuJoCo plant (sim.plant: mujoco, docs/mujoco.md),
# where friction decides whether the wheels roll, with Δf = d(t) = 0: the mismatch between
# the controllers' model (eqs. 48-55, rolling without slip) and the plant is the plant
# alone. compare_fig9's 20 initial postures (the same seed and ranges) at five
# ground-wheel friction coefficients μ, the plan's 114.9 s a run. d(t) = 0
# makes the disturbance seed irrelevant, so one seed stands for compare_fig9's ten.
# 6 × 5 × 20 = 600 runs on the scalar loop (the batched one runs the Appell plant only);
# a run the plant loses ends there, as an error row.
name: mujoco_friction
scenario: fig9_a
variants:                 # the README's comparison rows: kinematic + dynamic level
  fuzzy+fcmac: {}                                   # the paper's hierarchy (Case V-sat switches)
  fuzzy_signed+fcmac: {fuzzy.rule_table: signed}    # Δv < 0 allowed when the robot is ahead
  kanayama+fcmac: {fuzzy.controller: kanayama}
  kanayama+ctc: {fuzzy.controller: kanayama, fcmac.controller: ctc}
  kanayama+pi: {fuzzy.controller: kanayama, fcmac.controller: pi}
  none+fcmac: {fuzzy.controller: none}
group_by: [mujoco.friction_sliding, variant]
grid:
  sim.plant: [mujoco]
  sim.delta_f: [[0.0, 0.0]]            # the paper's uncertainty off
  sim.disturbance_amplitude: [0.0]     # and its disturbance
  mujoco.friction_sliding: [1.0, 0.8, 0.6, 0.4, 0.2]   # μ; 1.0 is config/mujoco.yaml's
random:                   # the 20 initial postures of compare_fig9
  count: 20
  seed: 9
  uniform:
    sim.initial_pose.0: [-17.5, -7.5]   # x_r(0) [m]
    sim.initial_pose.1: [-3.0, 3.0]     # y_r(0) [m]
    sim.initial_pose.2: [0.607, 1.607]  # θ(0) [rad]
