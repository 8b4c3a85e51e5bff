# Appendix B, Case IV: as Case III, plus the disturbance d(t) = 10·rand.
name: case_IV
description: "Case IV: Δf = 20, d(t) = 10·rand; FCMAC f̂ (eq. 76), no robust term"
paper: {figures: "18", claim: does not track}
sim: {delta_f: [20.0, 20.0], disturbance_amplitude: 10.0}
fcmac: {adapt_f: true, sigma_f: [0.0, 0.0], robust: none}
