<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>wmr_tracking</name>
  <version>0.1.0</version>
  <description>
    Trajectory tracking for a wheeled mobile robot: a curvature-constrained cubic B-spline
    planner, an 84-rule fuzzy kinematic compensator, an adaptive fuzzy-CMAC dynamic
    controller and a simulator of the robot's reduced Appell dynamics, as four nodes.
  </description>
  <maintainer email="wmr-tracking@users.noreply.github.com">wmr_tracking developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- bag_record, bag_play and plot also need the pure-Python `rosbags` (PyPI; rosdistro
       has no rosdep key for it) and `mcap` (PyPI): `pip install rosbags mcap` (pinned in
       requirements.lock).
       sweep needs `numba` for its batched loop (without it, it runs the scalar loop) and
       `dask[distributed]` for a Dask scheduler; tune needs `optuna`. All three from PyPI,
       pinned in requirements.lock, not declared here as rosdep keys:
       `pip install numba "dask[distributed]" optuna`.
       The planner pins BLAS to one thread with `threadpoolctl` (PyPI, pinned; Ubuntu's
       python3-threadpoolctl has no rosdep key): without it the plan is as the environment's
       BLAS threads make it (set OPENBLAS_NUM_THREADS=1 for the same plan everywhere). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>
  <test_depend>python3-mypy</test_depend>
  <test_depend>ament_index_python</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
