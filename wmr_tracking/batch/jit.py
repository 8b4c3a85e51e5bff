"""numba's ``njit(cache=True)`` with a cache that cannot outlive the source it compiled.

numba checks a cached function against its own file only. A kernel that calls a law
compiled from a core module keeps the law's machine code inlined in its own cache entry,
so after the core is edited it would go on running the old law. Here every function is
compiled with its cache in a directory named after a digest of all ``sources`` (the
kernel's file and every module it compiles laws from): editing any of them changes the
directory, and the next process compiles afresh.

The directory is under ``NUMBA_CACHE_DIR`` if set, else the package's ``__pycache__``
(numba's own default place), else ``~/.cache/wmr_tracking``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import types
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol, TypeVar

import numba
from numba.core import config as numba_config

F = TypeVar("F", bound=Callable[..., Any])

PREFIX = "numba-"
"""Cache directories are ``PREFIX`` + the sources' digest."""


def source_digest(sources: Sequence[Path]) -> str:
    """16 hex digits of SHA-256 over the sources' names and bytes, in the given order."""
    digest = hashlib.sha256()
    for path in sources:
        digest.update(path.name.encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def cache_base(package_dir: Path) -> Path:
    """Where the digest directories go: NUMBA_CACHE_DIR, ``__pycache__`` or the user's cache."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(os.environ["NUMBA_CACHE_DIR"])
    in_tree = package_dir / "__pycache__"
    if os.access(in_tree if in_tree.exists() else package_dir, os.W_OK):
        return in_tree
    return Path.home() / ".cache" / "wmr_tracking"


def cache_dir(sources: Sequence[Path]) -> Path:
    """The cache directory of code compiled from ``sources`` (the first is the kernel's file).

    Directories of other digests beside it are removed: they belong to sources that no
    longer exist.
    """
    base = cache_base(sources[0].parent)
    here = base / (PREFIX + source_digest(sources))
    if not here.exists() and base.exists():
        for stale in base.glob(PREFIX + "*"):
            shutil.rmtree(stale, ignore_errors=True)
    return here


class Decorator(Protocol):
    """What ``keyed_njit`` returns: ``decorate(func, inline="never")``."""

    def __call__(self, func: F, *, inline: str = "never") -> F:
        """``func`` compiled; ``inline="always"`` inlines it into compiled callers."""
        ...


def keyed_njit(sources: Sequence[Path], *, parallel: bool = False) -> Decorator:
    """``numba.njit(cache=True, parallel=parallel)`` with its cache in ``cache_dir(sources)``.

    A function that calls another plain function this decorator compiled before (a law
    calling a law, as ``pi_law`` calls ``clip``) is compiled with that name bound to
    the compiled one; the plain function and its module are left as they are.
    ``decorate(func, inline="always")`` has numba inline ``func`` into its compiled
    callers (numba's ``inline`` option). numba
    fixes a function's cache location when it is decorated, so the setting is made for
    the decoration only and numba's own configuration is left as it was.
    """
    where = str(cache_dir(sources))
    compiled_by_plain: dict[Callable[..., Any], Callable[..., Any]] = {}

    def decorate(func: F, *, inline: str = "never") -> F:
        bound = {
            name: compiled_by_plain[value]
            for name in func.__code__.co_names
            if isinstance(value := func.__globals__.get(name), types.FunctionType)
            and value in compiled_by_plain
        }
        target: Callable[..., Any] = func
        if bound:
            target = types.FunctionType(
                func.__code__, {**func.__globals__, **bound}, func.__name__,
                func.__defaults__, func.__closure__,
            )  # fmt: skip
            target.__qualname__ = func.__qualname__
            target.__module__ = func.__module__
        previous = numba_config.CACHE_DIR
        numba_config.CACHE_DIR = where
        try:
            compiled: F = numba.njit(cache=True, parallel=parallel, inline=inline)(target)
        finally:
            numba_config.CACHE_DIR = previous
        compiled_by_plain[func] = compiled
        return compiled

    return decorate
