"""Test-session environment: DDS on localhost, a domain of our own, checked fields."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from typing import TYPE_CHECKING

import pytest
from rosgraph import worker_default_domain

if TYPE_CHECKING:
    from test_nodes import Harness

# Every ROS participant this test session makes, in-process or in a child, stays on
# this machine and in a domain no other session on the machine is likely to use.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ["ROS_PYTHON_CHECK_FIELDS"] = "1"
# The session's base domain (the caller's ROS_DOMAIN_ID, else one from the PID): where
# test.rosgraph.fresh_domain starts in each worker's block of the range. Each worker's
# in-process default domain is at the top of the range, one each, outside the blocks.
os.environ.setdefault(
    "WMR_TEST_DOMAIN_BASE", os.environ.get("ROS_DOMAIN_ID", str(100 + os.getpid() % 100))
)
_worker = os.environ.get("PYTEST_XDIST_WORKER")
os.environ["ROS_DOMAIN_ID"] = str(worker_default_domain(int((_worker or "gw0")[2:] or 0)))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)


@pytest.fixture
def harness() -> Iterator[Harness]:
    """In-process nodes on a context of their own, on a fresh domain; closed afterwards.

    It first collects the garbage: a node an earlier test left undestroyed in a reference
    cycle (a node holds its callbacks, which hold the node) would otherwise be freed at
    some later collection, in the middle of a test. rcl keys each node's /rosout
    publisher by the node's name, so freeing a dead ``fuzzy_node`` unregisters the live
    ``fuzzy_node``'s publisher, and that node's log lines stop reaching /rosout
    (``test_nodes.py``'s ``test_a_leaked_node_of_the_same_name_does_not_silence_a_new_one``).
    """
    import gc

    import rclpy
    from rclpy.context import Context
    from rosgraph import fresh_domain
    from test_nodes import Harness

    gc.collect()
    context = Context()
    rclpy.init(context=context, domain_id=fresh_domain())
    h: Harness | None = None
    try:
        h = Harness(context)
        yield h
    finally:
        if h is not None:
            h.close()
        rclpy.shutdown(context=context)


# The longest test files first (pytest's --junitxml times, quiet machine): with
# ``pytest -n 2 --dist loadfile --no-loadscope-reorder`` the files go to the workers in
# this order, and a long file that starts last leaves one worker idle at the end.
# (Without --no-loadscope-reorder, xdist sends the files with the most tests first,
# which put test_readme's 3 tests, 210 s, at the end.)
LONGEST_FIRST = (
    "test_readme.py",
    "test_graph.py",
    "test_recording_under_load.py",
    "test_signals.py",
    "test_bag_plot.py",
    "test_bag_record_play.py",
    "test_realtime.py",
    "test_bag_offline.py",
    "test_params_graph.py",
    "test_lagging_readers.py",
    "test_mujoco_graph.py",
    "test_launcher_output.py",
)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Run the files of ``LONGEST_FIRST`` first, in that order; the rest as collected."""
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))
