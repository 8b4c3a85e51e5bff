"""The node names of the tools beside the four nodes: the sim waits for them by name.

``sim_node``'s ``wait_for_nodes`` lists these when the launcher or a parameters file
(``params_file``) starts the tool; each tool takes its name from here by default.
"""

OBSERVER = "wmr_observer"
"""The launcher's observer (``wmr_tracking.observer``)."""
RECORDER = "bag_recorder"
"""bag_record's node (``wmr_tracking.bag.recorder``)."""
BRIDGE = "foxglove_bridge"
"""foxglove_bridge's node (``wmr_tracking.foxglove_bridge``)."""
