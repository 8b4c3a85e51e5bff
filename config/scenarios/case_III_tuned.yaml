# NOT the paper's gains. Case III (Δf = 20, f̂ by eq. 72, no σ-modification) with the dynamic
# level alone and Λ, γ_f tuned by `tune case_III_gains --trials 300` (README, Results: Tuned
# gains). Written by that command as tune/case_III_gains/best.yaml, trial 274 of 300.
name: case_III_tuned
description: 'case_III TUNED (not the paper''s gains) by study case_III_gains (seed 1),
  trial 274: objective 3.311e-05 = mean over runs of (1·position_error_rms_m + 0.01·time_to_converge_s
  + 1e-05·torque_chatter_Nm_per_s) + 10 per run that does not converge, over 1 run(s); fcmac.gains.0.0=34.83,
  fcmac.gains.0.1=259.4, fcmac.gains.1.0=11.61, fcmac.gains.1.1=269.2, fcmac.gamma_f.0=2.525e+04, fcmac.gamma_f.1=9.225e+04'
paper: {figures: 15-17, claim: tracks}
sim:
  delta_f: [20.0, 20.0]
fcmac:
  adapt_f: true
  sigma_f: [0.0, 0.0]
  robust: none
  gains:
  - [34.83128599708212, 259.379531373131]
  - [11.610230066406345, 269.2295964972491]
  gamma_f: [25252.802639964528, 92246.41629059413]
fuzzy: {enabled: false}
