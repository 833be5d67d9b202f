"""Derived models on disk, keyed by content hash, so a run starts without sympy or scipy.

Deriving a bond graph (sympy) and discretising it (scipy's ``expm``) cost more than a short run.
Their results are stored under ``$SERVO_SIM_CACHE`` (default ``~/.cache/servo-sim``; ``off``
disables the cache) in files named by a SHA-256 of everything they depend on: the model file's
bytes, the parameter values, the kind of equations and the source of the code that derives them.
Editing the model file or that code therefore changes the key, and a stale entry is never
read. Unreadable entries are recomputed; entries that cannot be pickled are not stored.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import pickle
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

CACHE_ENV = "SERVO_SIM_CACHE"
_PACKAGE = Path(__file__).resolve().parent
# The code whose output is cached: a change to any of it invalidates every entry.
_SOURCES = (
    "bondgraph/*.py",
    "statespace.py",
    "ode.py",
    "models.py",
    "model_cache.py",
    "compiled.py",
)

T = TypeVar("T")


def cache_dir() -> Path | None:
    """Where entries live, or None when ``$SERVO_SIM_CACHE`` is ``off``."""
    value = os.environ.get(CACHE_ENV, "")
    if value.lower() == "off":
        return None
    if value:
        return Path(value)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "servo-sim"


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """SHA-256 of the deriving code's source files."""
    h = hashlib.sha256()
    for pattern in _SOURCES:
        for path in sorted(_PACKAGE.glob(pattern)):
            h.update(path.name.encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def file_digest(path: str | Path) -> str:
    """SHA-256 of a file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def key(*parts: Any) -> str:
    """The entry name for ``parts`` (strings, bytes, numbers, tuples) and the code version."""
    h = hashlib.sha256(code_version().encode())
    for part in parts:
        h.update(part if isinstance(part, bytes) else repr(part).encode())
        h.update(b"\x00")
    return h.hexdigest()


def cached(kind: str, name: str, compute: Callable[[], T]) -> T:
    """The entry ``kind-name`` if stored, else ``compute()``, stored when it pickles."""
    directory = cache_dir()
    if directory is None:
        return compute()
    path = directory / f"{kind}-{name}.pkl"
    unreadable = (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError,
                  TypeError, ValueError)  # fmt: skip
    with contextlib.suppress(*unreadable), path.open("rb") as f:
        return pickle.load(f)
    value = compute()
    try:
        data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError):
        return value  # e.g. a lambdified static law
    with contextlib.suppress(OSError):
        directory.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=".tmp-")
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    return value


def zoh_exponential(M: np.ndarray, h: float, expm: Callable[[], np.ndarray]) -> np.ndarray:
    """``expm(M h)`` of an augmented matrix, from the cache when this ``(M, h)`` was seen."""
    M = np.ascontiguousarray(M, dtype=np.float64)
    name = key(M.shape, M.tobytes(), float(h).hex())
    return cached("expm", name, expm)
