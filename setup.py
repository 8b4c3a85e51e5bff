"""ament_python build of wmr_tracking (colcon on a stock Jazzy, or pip in a venv)."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE = "wmr_tracking"

# Every executable `ros2 run wmr_tracking <name>` finds. Each is a small launcher in
# scripts/, installed to lib/wmr_tracking through data_files: pip ignores setup.cfg's
# install_scripts, so console_scripts alone would land only in bin/. pip and colcon copy
# (or, with --symlink-install, link) data_files as they are, so no shebang is rewritten:
# each script's sh header runs <prefix>/bin/python3 when the prefix has one (a venv), else
# the python3 on PATH (a colcon install on a stock Jazzy).
EXECUTABLES = sorted(glob("scripts/*"))

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(include=["wmr_*"]),
    python_requires=">=3.11",
    install_requires=["setuptools"],
    zip_safe=True,
    data_files=[
        ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
        (f"share/{PACKAGE}", ["package.xml"]),
        (f"share/{PACKAGE}/config", [*glob("config/*.yaml"), "config/foxglove_layout.json"]),
        (f"share/{PACKAGE}/config/scenarios", glob("config/scenarios/*.yaml")),
        (f"share/{PACKAGE}/config/sweeps", glob("config/sweeps/*.yaml")),
        (f"share/{PACKAGE}/config/tune", glob("config/tune/*.yaml")),
        (f"share/{PACKAGE}/launch", glob("launch/*.py")),
        (f"lib/{PACKAGE}", EXECUTABLES),
    ],
    maintainer="wmr_tracking developers",
    maintainer_email="wmr-tracking@users.noreply.github.com",
    description="B-spline planning, fuzzy kinematic compensation and adaptive fuzzy-CMAC "
    "tracking control of a wheeled mobile robot, as ROS 2 nodes.",
    license="Apache-2.0",
    tests_require=["pytest"],
)
