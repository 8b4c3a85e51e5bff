# The sgn / sat_B chattering contrast of Cases V (Figs. 22-23 vs 28-29) against the
# robust term's adaptation gain γ_e: Case V-sat's plant and controller (full hierarchy),
# with only the robust term's shape changed, over 10 disturbance seeds.
# 2 × 5 × 10 = 100 runs of 114.9 s at 1 kHz. γ_e = (0.01, 0.1) is the paper's.
name: robust_contrast
scenario: case_V_sat
variants:
  sat_B: {}                      # u_r = Ê·sat_B(eᵀPb), B = 0.05 (eq. 78)
  sgn: {fcmac.robust: sgn}       # u_r = Ê·sgn(eᵀPb) (eq. 77)
group_by: [variant, fcmac.gamma_e]
grid:
  fcmac.gamma_e: [[0.01, 0.1], [1.0, 1.0], [10.0, 10.0], [100.0, 100.0], [1000.0, 1000.0]]
  sim.disturbance_seed: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9]
