# fig9_a at a control rate of 200 Hz: the same hierarchy, uncertainty and start as fig9_a;
# the coarser step converges like 1 kHz and runs five times fewer steps.
name: fig9_a_200hz
description: "Fig. 9 (a) at 200 Hz: full hierarchy from x_r(0) = −7.5 m, y_r(0) = 0"
paper: {figures: "9", claim: converges}
sim:
  initial_pose: [-7.5, 0.0, 1.1071487177940904]
  delta_f: [20.0, 20.0]
  disturbance_amplitude: 10.0
  control_rate: 200.0
