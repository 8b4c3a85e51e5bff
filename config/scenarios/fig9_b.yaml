# Sec. 4, Fig. 9: as fig9_a, from x_r(0) = −17.5 m.
name: fig9_b
description: "Fig. 9 (b): full hierarchy from x_r(0) = −17.5 m, y_r(0) = 0"
paper: {figures: "9", claim: converges}
sim:
  initial_pose: [-17.5, 0.0, 1.1071487177940904]
  delta_f: [20.0, 20.0]
  disturbance_amplitude: 10.0
