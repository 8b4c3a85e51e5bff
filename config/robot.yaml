# Physical parameters of the three-wheeled robot, paper Sec. 2 and Sec. 4.
# The controllers' nominal model (f̄, Ḡ) and the simulated plant both use these.
a: 0.3           # wheel radius [m]
b: 1.0           # the paper's b: half the distance between the two wheels [m]
                 # (x2 = x1 + 2b sin θ, eq. 1); the wheel centres are 2b apart
rho_r: 0.5       # distance from Q_r (midpoint of the wheels) to the platform's mass centre [m]
length: 1.75     # platform length l [m]
width: 1.5       # platform width b̄ [m]
m_p: 20.0        # platform mass [kg]
m_w: 1.0         # mass of each wheel [kg]
m_w_rim: 2.0     # m'_w, mass of each wheel's rim [kg]; I_w = m'_w a² / 2 (eq. 49)
# The paper does not give the platform's inertia I_p. Assumption: a uniform l × b̄
# plate about its mass centre, I_p = m_p (l² + b̄²) / 12 = 8.854 kg m². Write a number
# here to override it. ρ_f = 0.75 m and m'_p = 6 kg appear in the paper's parameter
# list but in no equation, so they are not used.
I_p: null
