# The simulated plant and the clock it owns (paper Sec. 4 and Appendix B).
control_rate: 1000.0        # control steps per second [Hz]; the sim integrates one step of 1/rate
substeps: 1                 # RK4 steps per control step (torque and d(t) are held over the step)
# The plant the sim steps: appell (wmr_sim.dynamics: eqs. 48-55, rolling without slip, RK4 in
# `substeps` steps) or mujoco (wmr_sim.mujoco_plant: the same robot on contacts with friction,
# docs/mujoco.md; its solver and contact options are config/mujoco.yaml, the scenario component
# `mujoco`; `substeps` is then unused). Δf + d(t) below apply to either plant.
plant: appell
# Initial posture (x_r [m], y_r [m], θ [rad]) of Q_r, the midpoint of the wheels. This is
# the start of the default plan (the paper's waypoints at scale ½, heading atan2(8, 4)).
initial_pose: [-12.5, 0.0, 1.1071487177940904]
# Uncertainty and disturbance, added to the 2nd and 4th rows of f (φ̈1 and θ̈) [rad/s²].
delta_f: [0.0, 0.0]         # constant Δf (Cases II-V: 20, 20)
disturbance_amplitude: 0.0  # d(t) = amplitude · rand, rand ~ U(0, 1) per row, per control step
disturbance_seed: 0         # seed of the generator that draws d(t)
