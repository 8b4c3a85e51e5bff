# Gains at which the robust term matters, for the sgn/sat_B chattering contrast of Case V.
# With the paper's γ_e = (0.01, 0.1) the bound Ê stays below 0.09 rad/s², far below
# Δf + d(t) = 20 + 10·rand, so sgn and sat_B give the same torques, and with σ_f = 0.4 f̂
# stays below 1: the dynamic level alone does not track (README, Results). Here the
# smooth robust term of Case V-sat, with the dynamic level alone, has to carry the
# uncertainty: γ_e, σ_e and B are tuned for tracking at low torque variation, over three
# disturbance seeds (Ê̇ = γ_e |eᵀPb| − σ_e Ê, eq. 35, settles at γ_e |eᵀPb| / σ_e). Then
# run Case V-sgn at the tuned gains for the contrast:
#   python -m wmr_tracking.tune chatter --trials 100
#   python -m wmr_tracking.scenario tune/chatter/best.yaml   # sat_B, tuned
#   (and the same file with fcmac: {robust: sgn})
name: chatter
description: "Case V-sat, dynamic level alone: γ_e, σ_e and B at which Ê·sat_B(eᵀPb) carries Δf + d"
scenarios: [case_V_sat]
fixed: {fuzzy.enabled: false}
seeds: {key: sim.disturbance_seed, values: [0, 1, 2]}
t_end: null
seed: 1
params:
  fcmac.gamma_e.0: {low: 0.01, high: 1000.0, log: true}
  fcmac.gamma_e.1: {low: 0.01, high: 1000.0, log: true}
  fcmac.sigma_e.0: {low: 0.0001, high: 1.0, log: true}
  fcmac.sigma_e.1: {low: 0.0001, high: 1.0, log: true}
  fcmac.sat_boundary: {low: 0.001, high: 1.0, log: true}
objective:
  # 1 s later to converge costs as much as 1 cm of RMS error, and so do 1,000 N·m/s of
  # torque variation; a run that does not converge counts its length plus the penalty.
  weights: {position_error_rms_m: 1.0, time_to_converge_s: 0.01, torque_chatter_Nm_per_s: 1.0e-5}
  not_converged_penalty: 10.0
