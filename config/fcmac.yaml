# Adaptive fuzzy-CMAC dynamic controller, paper Sec. 3.2 (eqs. 13-19, 24, 32-35) with
# the parameters of Sec. 4 (eqs. 56-60). These defaults are the paper's final design,
# Case V with the smooth robust term; the case scenarios switch parts off.
#
# Control law (eq. 24), per subsystem i = 1 (φ1), 2 (θ), with e_i = y_c,i − y_i:
#   τ = (Ḡ + Ĝ)⁻¹ [−f̄ − f̂ + ÿ_d + Λᵀe + u_r]
#
# The controller (wmr_fcmac.baselines.dynamic_controller; read-only on fcmac_node):
#   fcmac  the paper's law below, with its switches (adapt_f, robust, ...)
#   ctc    computed torque on the nominal model, no adaptation: τ = Ḡ⁻¹[−f̄ + ÿ_d + Λᵀe],
#          the FCMAC with f̂ ≡ 0, Ĝ ≡ 0, u_r ≡ 0 (same e, Λ = gains and torque clip)
#   pi     a PI loop on each wheel's speed, as a ros2_control user runs under
#          diff_drive_controller: φ̇1_c = (v_c − b ω_c)/a, φ̇2_c = (v_c + b ω_c)/a,
#          τ_i = clip(K_p e_i + K_i ∫e_i, ±torque_limit), e_i = φ̇i_c − φ̇i; the integral
#          is frozen while the raw torque exceeds the limit (anti-windup).
controller: fcmac
gains: [[200.0, 30.0], [200.0, 30.0]]   # Λ: (λ_i1, λ_i2) for φ1 and θ (eq. 57)
# (K_p [N m s/rad], K_i [N m/rad]) of the pi controller, the same for both wheels. From
# the nominal wheel dynamics: in wheel coordinates the torque-to-acceleration matrix is
# T G (T maps (φ̇1, θ̇) to (φ̇1, φ̇2)), whose diagonal is 0.982 rad/s² per N m for this
# robot (robot.yaml), so each wheel is J φ̈ = τ + coupling with J = 1/0.982 = 1.02 kg m².
# PI on J s φ̇ = τ: closed loop J s² + K_p s + K_i, placed at a double pole
# ω_n = 20 rad/s (ζ = 1, the FCMAC's error poles are at 10 and 20 rad/s, Λ above):
# K_p = 2 ζ ω_n J = 40.7, K_i = ω_n² J = 407, rounded to 40 and 400.
pi_gains: [40.0, 400.0]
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
