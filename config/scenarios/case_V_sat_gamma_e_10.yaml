# NOT the paper's gains: Case V-sat with γ_e = (10, 10) instead of (0.01, 0.1); the
# smooth sat_B term does not chatter where case_V_sgn_gamma_e_10 does (Figs. 28-29).
name: case_V_sat_gamma_e_10
description: "Case V-sat with γ_e = 10 (a faster robust bound; not the paper's gains)"
paper: {figures: "24-29", claim: tracks; smooth torques}
sim: {delta_f: [20.0, 20.0], disturbance_amplitude: 10.0}
fcmac: {gamma_e: [10.0, 10.0]}
