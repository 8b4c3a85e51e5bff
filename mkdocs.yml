site_name: wmr_tracking
site_description: Fuzzy CMAC trajectory tracking for a wheeled mobile robot, as ROS 2 Jazzy nodes in Python
docs_dir: docs
site_dir: site
theme:
  name: mkdocs
nav:
  - Home: index.md
  - Using it: usage.md
  - ROS interface: ros_interface.md
  - Parameters: parameters.md
  - Controllers: controllers.md
  - Bags: bags.md
  - Foxglove: foxglove.md
  - Sweeps and tuning: sweeps_tuning.md
  - Results: results.md
  - Performance: performance.md
  - Under load: under_load.md
  - MuJoCo plant: mujoco.md
  - Architecture: architecture.md
  - Reading notes: paper_notes.md
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
