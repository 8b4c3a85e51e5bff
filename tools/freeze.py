"""Print `name==version` for every distribution pip installed (it has a RECORD).

The ROS wheels also register metadata-only entries such as `rclpy==7.1.5` that no index
serves; `pip freeze` lists them and `pip install -r` then fails. Those have no RECORD.
"""

import importlib.metadata as md

pins = {
    f"{d.metadata['Name']}=={d.version}"
    for d in md.distributions()
    if d.read_text("RECORD") is not None and d.metadata["Name"].lower() != "pip"
}
print("\n".join(sorted(pins, key=str.lower)))
