# Appendix B, Case V (first): as Case IV, plus the robust term Ê·sgn(eᵀPb), eq. 77
# (no σ-modification).
name: case_V_sgn
description: "Case V-sgn: Δf = 20, d(t) = 10·rand; FCMAC + u_r = Ê·sgn(eᵀPb) (eq. 77)"
paper: {figures: "19-23", claim: tracks; torques chatter}
sim: {delta_f: [20.0, 20.0], disturbance_amplitude: 10.0}
fcmac: {adapt_f: true, sigma_f: [0.0, 0.0], robust: sgn, sigma_e: [0.0, 0.0]}
