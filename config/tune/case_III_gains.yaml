# With which FCMAC gains does Case III (Δf = 20, f̂ by eq. 72, no σ-modification) converge
# with the dynamic level alone in 115 s? With the paper's gains it does not (README,
# Results: f̂ reaches only 10.5 and 9.1 of Δf = 20). Run it:
#   python -m wmr_tracking.tune case_III_gains --trials 300
#
# Tuned: Λ = (λ_i1, λ_i2) per subsystem (the error dynamics ë + λ2 ė + λ1 e, eq. 57; paper
# 200, 30) and γ_f (eq. 72; paper 60, 40). Not tuned: q (P ∝ q, so q only rescales γ_f),
# σ_f (0 by the case's definition) and the receptive fields (their products are
# normalized, so a constant Δf is fitted whatever their means and widths).
name: case_III_gains
description: "Case III, dynamic level alone: Λ and γ_f for f̂ to learn Δf = 20 within 115 s"
scenarios: [case_III]
fixed: {fuzzy.enabled: false}     # the dynamic level alone
t_end: null                       # to the end of the plan (114.9 s)
seed: 1
params:
  fcmac.gains.0.0: {low: 10.0, high: 5000.0, log: true}    # λ11 [1/s²]
  fcmac.gains.0.1: {low: 2.0, high: 300.0, log: true}      # λ12 [1/s]
  fcmac.gains.1.0: {low: 10.0, high: 5000.0, log: true}    # λ21
  fcmac.gains.1.1: {low: 2.0, high: 300.0, log: true}      # λ22
  fcmac.gamma_f.0: {low: 10.0, high: 100000.0, log: true}
  fcmac.gamma_f.1: {low: 10.0, high: 100000.0, log: true}
objective:
  # 1 s later to converge costs as much as 1 cm of RMS error; a run that does not
  # converge counts its full length plus the penalty.
  weights: {position_error_rms_m: 1.0, time_to_converge_s: 0.01, torque_chatter_Nm_per_s: 1.0e-5}
  not_converged_penalty: 10.0
