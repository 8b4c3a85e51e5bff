# Sec. 4, Fig. 9: the full hierarchy (fuzzy compensator + FCMAC with the smooth robust
# term, under Δf = 20 and d(t) = 10·rand) from x_r(0) = −7.5 m, 5 m to the side of
# the start (−12.5, 0) of the path at waypoint scale ½.
name: fig9_a
description: "Fig. 9 (a): full hierarchy from x_r(0) = −7.5 m, y_r(0) = 0"
paper: {figures: "9", claim: converges}
sim:
  initial_pose: [-7.5, 0.0, 1.1071487177940904]
  delta_f: [20.0, 20.0]
  disturbance_amplitude: 10.0
