# fig9_a at a control rate of 100 Hz (the demo's run): the same hierarchy, uncertainty and
# start as fig9_a; headless it converges at 13.84 s (1 kHz: 13.83 s, 200 Hz: 13.88 s) with ten times fewer steps.
name: fig9_a_100hz
description: "Fig. 9 (a) at 100 Hz: full hierarchy from x_r(0) = −7.5 m, y_r(0) = 0"
paper: {figures: "9", claim: converges}
sim:
  initial_pose: [-7.5, 0.0, 1.1071487177940904]
  delta_f: [20.0, 20.0]
  disturbance_amplitude: 10.0
  control_rate: 100.0
