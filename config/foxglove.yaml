# foxglove_bridge: the running graph over the Foxglove WebSocket protocol (docs/foxglove.md).
host: 127.0.0.1           # address the WebSocket server listens on (0.0.0.0: every interface)
port: 8765                # its TCP port (0: any free port)
scene_rate: 30.0          # [Hz] wall time: the 3D view (transform, trail) is sent at most this often
forward_rate: 20.0        # [Hz] wall time: each ROS topic forwards its newest message at most this
                          # often (0: every message, as received)
discovery_period: 0.5     # [s] wall time between looks at the graph for new topics
trail_spacing: 0.02       # [m] a trail point at least this far from the previous one
trail_points: 20000       # most points the trail keeps; the oldest go first
trail_segment: 200        # points per trail entity (a closed one is sent once)
wheel_width: 0.12         # [m] drawn wheel width (robot.yaml's model has none)
platform_height: 0.15     # [m] drawn platform thickness
