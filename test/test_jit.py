"""The batched loop's compiled laws: the cores' own functions, in a cache that cannot go stale."""

from __future__ import annotations

import inspect
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from wmr_tracking.batch import jit
from wmr_tracking.batch import kernel as K  # noqa: N812

LAW = "def f(x):\n    return x + {}\n"
KERNEL = textwrap.dedent(
    """
    import sys
    from pathlib import Path

    import numba

    import law

    if sys.argv[1] == "keyed":
        from wmr_tracking.batch.jit import keyed_njit

        njit = keyed_njit((Path(__file__), Path(law.__file__)))
    else:
        njit = numba.njit(cache=True)
    f = njit(law.f)


    @njit
    def g(x):
        return 2.0 * f(x)


    print(g(1.0))
    """
)


def run_kernel(directory: Path, mode: str) -> float:
    """g(1.0) printed by a fresh process compiling (or loading) ``directory``'s kernel."""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    done = subprocess.run(
        [sys.executable, "kernel.py", mode],
        cwd=directory,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    return float(done.stdout.strip().splitlines()[-1])


def edit_law(directory: Path, constant: str) -> None:
    """Rewrite law.py with ``constant`` (same length), its mtime moved on by 10 s."""
    path = directory / "law.py"
    stat = path.stat()
    path.write_text(LAW.format(constant), encoding="utf-8")
    os.utime(path, ns=(stat.st_atime_ns, stat.st_mtime_ns + 10_000_000_000))


@pytest.mark.parametrize(("mode", "after_edit"), [("keyed", 6.0), ("plain", 4.0)])
def test_an_edited_law_is_compiled_again(tmp_path: Path, mode: str, after_edit: float) -> None:
    # numba's own cache (plain) keeps the old law inside the caller: the hazard this
    # module's keyed cache removes.
    (tmp_path / "kernel.py").write_text(KERNEL, encoding="utf-8")
    (tmp_path / "law.py").write_text(LAW.format("1.0"), encoding="utf-8")
    assert run_kernel(tmp_path, mode) == 4.0
    assert run_kernel(tmp_path, mode) == 4.0  # from the cache
    assert list((tmp_path / "__pycache__").rglob("*.nbi")), "nothing was cached"
    edit_law(tmp_path, "2.0")
    assert run_kernel(tmp_path, mode) == after_edit


def test_every_compiled_function_of_the_kernel_comes_from_its_sources() -> None:
    compiled = {
        name: Path(inspect.getfile(value.py_func)).resolve()
        for name, value in vars(K).items()
        if hasattr(value, "py_func") and hasattr(value, "signatures")
    }
    laws = {"clip", "wrap", "kanayama", "pi_law", "rk4", "trapezoid", "fcmac_law", "advance"}
    assert laws <= set(compiled)
    sources = {p.resolve() for p in K.SOURCES}
    # every function comes from a source, and every source gives a function: no stale key
    assert set(compiled.values()) == sources
    assert len(sources) == len(K.SOURCES)


def test_the_digest_follows_every_byte_of_every_source(tmp_path: Path) -> None:
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("x = 1\n", encoding="utf-8")
    b.write_text("y = 2\n", encoding="utf-8")
    before = jit.source_digest((a, b))
    assert len(before) == 16
    b.write_text("y = 3\n", encoding="utf-8")
    assert jit.source_digest((a, b)) != before
    b.write_text("y = 2\n", encoding="utf-8")
    assert jit.source_digest((a, b)) == before


def test_the_cache_goes_where_asked_and_old_digests_go(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    source = tmp_path / "pkg" / "k.py"
    source.parent.mkdir()
    source.write_text("x = 1\n", encoding="utf-8")
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    here = jit.cache_dir((source,))
    assert here.parent == source.parent / "__pycache__"
    assert here.name == jit.PREFIX + jit.source_digest((source,))
    here.mkdir(parents=True)
    source.write_text("x = 2\n", encoding="utf-8")
    new = jit.cache_dir((source,))
    assert new != here and not here.exists()
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "user"))
    assert jit.cache_dir((source,)).parent == tmp_path / "user"
