# Appendix B, Case II: Δf = 20 in the plant, the same nominal law as Case I.
name: case_II
description: "Case II: Δf1 = Δf2 = 20 rad/s²; nominal law, no adaptation"
paper: {figures: "14", claim: does not track}
sim: {delta_f: [20.0, 20.0]}
fcmac: {adapt_f: false, robust: none}
