# Appendix B, Case V (second): as Case IV, plus the smooth robust term Ê·sat_B(eᵀPb)
# and σ-modification, eq. 78. These are config/fcmac.yaml's defaults.
name: case_V_sat
description: "Case V-sat: Δf = 20, d(t) = 10·rand; FCMAC + u_r = Ê·sat_B(eᵀPb), σ-modification (eq. 78)"
paper: {figures: "24-29", claim: tracks; smooth torques}
sim: {delta_f: [20.0, 20.0], disturbance_amplitude: 10.0}
