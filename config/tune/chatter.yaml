# Gains at which the robust term matters, for the sgn/sat_B chattering contrast of Case V.
# With the paper's γ_e = (0.01, 0.1) the bound Ê stays below 0.09 rad/s², far below
# d(t) = 10·rand, so sgn and sat_B give the same torques (README, Results). Here the
# smooth sat_B term of Case V-sat is tuned for tracking at low torque variation over three
# disturbance seeds; run Case V-sgn with the tuned γ_e, σ_e for the contrast:
#   python -m wmr_tracking.tune chatter --trials 100
#   python -m wmr_tracking.scenario tune/chatter/best.yaml   # sat_B, tuned
#   (then best.yaml with fcmac.robust: sgn)
name: chatter
description: "Case V-sat: γ_e, σ_e and B at which the robust term Ê·sat_B(eᵀPb) matters"
scenarios: [case_V_sat]
seeds: {key: sim.disturbance_seed, values: [0, 1, 2]}
t_end: null
seed: 1
params:
  fcmac.gamma_e.0: {low: 0.01, high: 100.0, log: true}
  fcmac.gamma_e.1: {low: 0.01, high: 100.0, log: true}
  fcmac.sigma_e.0: {low: 0.001, high: 1.0, log: true}
  fcmac.sigma_e.1: {low: 0.001, high: 1.0, log: true}
  fcmac.sat_boundary: {low: 0.005, high: 1.0, log: true}
objective:
  # 1,000 N·m/s of torque variation costs as much as 1 cm of RMS error.
  weights: {position_error_rms_m: 1.0, torque_chatter_Nm_per_s: 1.0e-5}
  not_converged_penalty: 10.0
