# Appendix B, Case III: as Case II, plus the FCMAC estimate f̂ with eq. 72's adaptive
# law (no σ-modification).
name: case_III
description: "Case III: Δf = 20; FCMAC f̂, ẇ = −γ_f (eᵀPb) Φ (eq. 72)"
paper: {figures: "15-17", claim: tracks}
sim: {delta_f: [20.0, 20.0]}
fcmac: {adapt_f: true, sigma_f: [0.0, 0.0], robust: none}
