# Options of the four nodes that are not part of the algorithms (topics' frames, timing,
# fault handling). One section per node; every key is also a ROS parameter of that node.
planner_node:
  frame_id: odom            # frame of the published Path
  start_time: 0.0           # [s] ROS time of the plan's first pose (sim time starts at 0)
fuzzy_node:
  use_stamped: true         # publish geometry_msgs/TwistStamped (false: plain Twist)
  diagnostics_every: 10     # publish the diagnostics every N control steps
  odom_frame: odom          # the odometry frame: a plan in another frame is refused
  frame_alias: ""           # a frame that coincides with odom_frame (map, for Nav2), or none
fcmac_node:
  use_stamped: true         # expect TwistStamped on cmd_vel (false: plain Twist, latest one is used)
  left_joint: left_wheel_joint
  right_joint: right_wheel_joint
  odom_timeout: 0.5         # [s] wall time without odometry after which zero torque is published
  diagnostics_every: 10     # publish the diagnostics every N control steps
  odom_frame: odom          # the odometry frame: a plan in another frame is refused
  frame_alias: ""           # a frame that coincides with odom_frame (map, for Nav2), or none
sim_node:
  mode: lockstep            # lockstep: step when the torque answering the last state arrives;
                            # realtime: step on a wall-clock timer, holding the newest answer
  lockstep_input: stamped   # lockstep answers: stamped (wheel_torques_stamped, matched to the
                            # state by its stamp) or plain (wheel_torques, the next message)
  t_end: 0.0                # [s] stop stepping at this sim time (0: never)
  torque_timeout: 1.0       # [s] wall time: in realtime, without an answer within max_lag the sim steps on with zero torque
  max_lag: 0.02             # [s] sim time: in realtime, an older answer is not applied, the tick waits (fig9_a diverges from 0.04)
  answer_timeout: 2.0       # [s] wall time: in lockstep, without an answer the sim looks for the controller:
                            # alive, it waits on; gone, it steps on with zero torque
  recorder_window: 0        # [steps] lockstep: hold the next state while bag_record is more than this many
                            # steps behind (0: do not wait for a recorder; the launcher's --record sets it)
  wait_for_subscribers: [0, 0]  # hold the first state until (odom, joint_states) have this many readers
  wait_for_nodes: ""        # and until these nodes (names, comma-separated) read both (the launcher's observer...)
  startup_retry: 0.5        # [s] wall time between re-publications of the first state until answered
  clock_period: 0.01        # [s] sim time between /clock messages (0: every step); 100 Hz like a rosbag2 --clock
  frame_id: odom
  child_frame_id: base_link
  left_joint: left_wheel_joint
  right_joint: right_wheel_joint
