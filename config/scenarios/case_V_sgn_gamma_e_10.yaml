# NOT the paper's gains: Case V-sgn with γ_e = (10, 10) instead of (0.01, 0.1), so that
# the robust bound Ê grows large enough to matter. With it the sgn term chatters, as
# the paper's Figs. 22-23 show; compare case_V_sat_gamma_e_10.
name: case_V_sgn_gamma_e_10
description: "Case V-sgn with γ_e = 10 (a faster robust bound; not the paper's gains)"
paper: {figures: "19-23", claim: tracks; torques chatter}
sim: {delta_f: [20.0, 20.0], disturbance_amplitude: 10.0}
fcmac: {adapt_f: true, sigma_f: [0.0, 0.0], robust: sgn, sigma_e: [0.0, 0.0], gamma_e: [10.0, 10.0]}
