"""The test sessions' ROS domains: in the range asked for, never shared between workers."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st
from rosgraph import default_domain, domain_range, nth_domain


def test_the_range_comes_from_the_environment(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WMR_TEST_DOMAINS", "116-230")
    assert domain_range() == (116, 230)
    monkeypatch.delenv("WMR_TEST_DOMAINS")
    assert domain_range() == (1, 230)


@given(
    first=st.integers(0, 100),
    size=st.integers(4, 132),
    workers=st.integers(1, 2),
    base=st.integers(0, 1000),
)
def test_workers_never_share_a_domain(first: int, size: int, workers: int, base: int) -> None:
    last = first + size - 1
    taken = {
        w: {nth_domain(first, last, workers, w, base + n) for n in range(3 * size)}
        for w in range(workers)
    }
    defaults = {default_domain(first, last, w) for w in range(workers)}
    assert len(defaults) == workers and all(first <= d <= last for d in defaults)
    for w, domains in taken.items():
        assert all(first <= d <= last for d in domains)
        assert not domains & defaults
        for other in range(w + 1, workers):
            assert not domains & taken[other]
    # an odd size as an even one: every worker gets as many domains
    assert len({len(d) for d in taken.values()}) == 1


def test_too_small_a_range_is_refused() -> None:
    with pytest.raises(ValueError, match="WMR_TEST_DOMAINS 5-7: fewer than 2 domains a worker"):
        nth_domain(5, 7, 2, 0, 0)


@pytest.mark.parametrize(
    ("text", "match"),
    [("116", "must be LO-HI, got '116'"), ("a-b", "must be LO-HI"),
     ("200-100", "must lie in 0-232, got '200-100'"), ("1-300", "must lie in 0-232")],
)  # fmt: skip
def test_a_bad_range_is_refused(monkeypatch: pytest.MonkeyPatch, text: str, match: str) -> None:
    monkeypatch.setenv("WMR_TEST_DOMAINS", text)
    with pytest.raises(ValueError, match=match):
        domain_range()
