"""The simulated robot: kinematics eq. 7 and the reduced Appell dynamics eqs. 48-55."""
