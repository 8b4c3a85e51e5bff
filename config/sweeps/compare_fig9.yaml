# The README's comparison, Fig. 9 column: each controller pair from 20 initial postures
# (seeded draws around the start of the path, (-12.5, 0), heading 1.107 rad) under Case V's
# plant (Δf = 20, d(t) = 10·rand), each with 10 disturbance seeds: 6 × 20 × 10 = 1,200 runs
# of 114.9 s at 1 kHz (about 2-3 minutes on 2 cores with the batched loop).
name: compare_fig9
scenario: fig9_a
variants:                 # the README's comparison rows: kinematic + dynamic level
  fuzzy+fcmac: {}                                   # the paper's hierarchy (Case V-sat switches)
  fuzzy_signed+fcmac: {fuzzy.rule_table: signed}    # Δv < 0 allowed when the robot is ahead
  kanayama+fcmac: {fuzzy.controller: kanayama}
  kanayama+ctc: {fuzzy.controller: kanayama, fcmac.controller: ctc}
  kanayama+pi: {fuzzy.controller: kanayama, fcmac.controller: pi}
  none+fcmac: {fuzzy.controller: none}
group_by: [variant]      # one summary row per controller pair
grid:
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
random:                   # the 20 initial postures, the same for every pair and seed
  count: 20
  seed: 9
  uniform:
    sim.initial_pose.0: [-17.5, -7.5]   # x_r(0) [m]: Fig. 9's two postures are the ends
    sim.initial_pose.1: [-3.0, 3.0]     # y_r(0) [m]
    sim.initial_pose.2: [0.607, 1.607]  # θ(0) [rad]: the path's heading ± 0.5
