# Adaptive fuzzy-CMAC dynamic controller, paper Sec. 3.2 (eqs. 13-19, 24, 32-35) with
# the parameters of Sec. 4 (eqs. 56-60). These defaults are the paper's final design,
# Case V with the smooth robust term; the case scenarios switch parts off.
#
# Control law (eq. 24), per subsystem i = 1 (φ1), 2 (θ), with e_i = y_c,i − y_i:
#   τ = (Ḡ + Ĝ)⁻¹ [−f̄ − f̂ + ÿ_d + Λᵀe + u_r]
gains: [[200.0, 30.0], [200.0, 30.0]]   # Λ: (λ_i1, λ_i2) for φ1 and θ (eq. 57)
q: [30.0, 30.0]                         # Q_i = q_i · I (eq. 58); P_i solves A_iᵀP_i + P_iA_i = −Q_i
# FCMAC receptive fields (eqs. 13-19): 3 layers × 2 blocks per input, Gaussian
# exp(−(r − m)²/σ²), 12 normalized products, over the two FCMAC inputs r (the paper's
# s1, s2, hence the names means_s1 ...):
#   measured  -> (φ̇1, θ̇) of the robot [rad/s] (f depends only on these)
#   reference -> (φ̇1_c, θ̇_c), the compensated velocity reference [rad/s]
inputs: measured
means_s1: [[-1.0, 5.0], [-5.0, 1.0], [-3.0, 3.0]]   # eq. 56 as printed: (block 1, block 2) per layer
means_s2: [[-1.0, 5.0], [-5.0, 1.0], [-3.0, 3.0]]
widths_s1: [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]     # σ
widths_s2: [[1.0, 1.0], [1.0, 1.0], [1.0, 1.0]]
# Adaptive law for f̂ (eq. 33): ẇ_f,i = −(γ_f,i (e_iᵀP_ib) Φ + σ_f,i w_f,i)
adapt_f: true
gamma_f: [60.0, 40.0]
sigma_f: [0.4, 0.4]
# Adaptive law for Ĝ (eq. 34), off in all of the paper's cases. ĝ_i = Φ W_g,i and
#   Ẇ_g,i = −(γ_g,i (e_iᵀP_ib) Φᵀ τᵀ + σ_g,i W_g,i).
# Guard: each weight stays within ±g_guard·σmin(Ḡ)/2, so that
#   σmin(Ḡ + Ĝ) ≥ (1 − g_guard)·σmin(Ḡ) and Ḡ + Ĝ stays invertible.
adapt_g: false
gamma_g: [4.0, 2.0]
sigma_g: [0.1, 0.1]
g_guard: 0.5
# Robust term u_r,i = Ê_i · sgn(e_iᵀP_ib) (eq. 77) or Ê_i · sat_B(e_iᵀP_ib) (eqs. 32, 78),
# Ê̇_i = γ_e,i |e_iᵀP_ib| − σ_e,i Ê_i (eq. 35). none -> u_r = 0, Ê not adapted.
robust: sat
gamma_e: [0.01, 0.1]
sigma_e: [0.01, 0.1]
sat_boundary: 0.05      # B: the paper does not give it (this project's choice)
initial_weight: 0.0     # every w_f at t = 0
initial_E: [0.0, 0.0]   # Ê at t = 0
torque_limit: 1000.0    # |τ1|, |τ2| are clipped to this [N m]
