# The MuJoCo plant (wmr_sim/mujoco_plant.py, docs/mujoco.md): a contact-dynamics model of
# the robot of config/robot.yaml, to check the Appell plant (eqs. 48-55) against and to see
# where its no-slip assumption fails. The robot's own numbers stay in config/robot.yaml;
# this file holds only what the paper's model does not have: the solver, the contact and
# where the caster sits.
#
# Timestep and integrator. MuJoCo's contact solver works at its own fixed step; a control
# period of the plant is a whole number of these steps (the torque and Δf + d held over it).
# 1 ms is the project's control period at 1 kHz (config/sim.yaml): one MuJoCo step per
# control step. Both of MuJoCo's errors against the Appell plant scale with it
# (docs/mujoco.md): the first-order integrator lags a constant acceleration A by A·h·t/2
# (2.6 mm after 10 s at 0.5 m/s²), and a rolling, turning wheel creeps by about its
# velocity-product acceleration × the contact time constant / 2. Halving it halves both.
# "Euler" is MuJoCo's semi-implicit Euler. "implicitfast" differs from it only by treating
# joint damping and velocity-dependent actuator forces implicitly; this model has neither,
# so both give the same trajectory (measured), and Euler does less work per step. RK4 costs
# four evaluations per step; it removes the integrator's lag on a straight run but doubles
# the error where the robot turns (measured), since the contact creep dominates there.
timestep: 0.001            # MuJoCo step h [s]; must divide the control period
integrator: Euler          # one of Euler, implicit, implicitfast, RK4
# Friction cone: elliptic keeps the friction force's direction and its limit μ·N exact in
# every direction (a pyramid of 4 facets reaches μ·N only along its edges' planes).
cone: elliptic             # one of pyramidal, elliptic
# Ground-wheel friction, MuJoCo's three coefficients. The paper's wheels roll without
# sliding (constraints xiv-xvi, eq. 3); 1.0 is dry rubber on concrete. Both tangential
# directions slide at `sliding`. Torsional and rolling friction are zero because the
# paper's point contact resists neither spin about the vertical (the wheels turn about it
# when the robot does) nor rolling; a value > 0 switches the contact to condim 4 or 6.
friction_sliding: 1.0      # Coulomb coefficient μ [-]
friction_torsional: 0.0    # torsional coefficient [m] (a contact patch's radius)
friction_rolling: 0.0      # rolling-resistance coefficient [m]
# MuJoCo's soft-contact parameters for every contact: solref = (time constant [s], damping
# ratio [-]) and solimp = (d0, dwidth, width [m], midpoint, power). MuJoCo drives a
# contact's slip velocity s by its reference acceleration −(2/time constant)·s but leaves
# out the velocity-product term J̇q̇, so a wheel that rolls while the robot turns creeps at
# s ≈ |J̇q̇| × time constant / 2. The time constant is therefore the smallest MuJoCo
# allows, 2 timesteps (MuJoCo raises a smaller one to it: a stiffer contact is unstable): the
# errors of docs/mujoco.md where the robot turns are 16-19 times smaller than with
# MuJoCo's default 0.02 s (turning: 2.8 mm against 44 mm over 10 s). The wheels sink < 1 µm
# under their load, so they roll on the radius a to 2e-6. Damping ratio 1: critical.
# Impedance d0 = 0.999 (MuJoCo's default 0.9): a soft constraint passes on the fraction
# 1 − d of what a rigid one would stop, so MuJoCo's accelerations under a force (a torque,
# Δf + d) are the rigid model's to 0.2 % (1.6 % with d0 = 0.99). The trajectories are the
# same either way (measured); d rises to dwidth only past 1 mm of penetration.
solref: [0.002, 1.0]
solimp: [0.999, 0.9999, 0.001, 0.5, 2.0]
# Noslip iterations: MuJoCo's post-pass on the friction forces (0 = off). It targets the
# same reference acceleration, so it does not remove the creep above (measured: 10
# iterations leave every error of docs/mujoco.md unchanged to 0.01 mm) and adds work to
# each step. Off.
noslip_iterations: 0
# The caster, modelled as a frictionless ball fixed under the platform: it carries its
# share of the weight and nothing else, which is all the paper's model asks of it (its
# equations have no caster term). Placed ρ_r + ρ_f = 1.25 m ahead of Q_r, reading the
# paper's unused ρ_f = 0.75 m as the distance from the platform's mass centre to the caster.
caster_x: 1.25             # caster contact point ahead of Q_r [m]
caster_radius: 0.05        # ball radius [m]
# The platform's pitch and roll inertias do not enter eq. 49 (the platform stays level,
# constraints iv-v) but MuJoCo needs them: a uniform l × b̄ × h plate of this thickness.
plate_thickness: 0.05      # h [m]
