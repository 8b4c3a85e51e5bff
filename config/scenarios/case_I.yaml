# Appendix B, Case I: f and G known, the nominal computed-torque law.
name: case_I
description: "Case I: f, G known; u = G⁻¹[−f + ÿ_d + Λᵀe], no adaptation"
paper: {figures: "10-13", claim: tracks}
fcmac: {adapt_f: false, robust: none}
