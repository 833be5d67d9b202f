"""SIGTERM and SIGHUP end a command the way Ctrl-C does, and the command can say which it was.

``timeout``, CI runners, systemd and docker stop a process with SIGTERM, and a closed terminal
sends SIGHUP. Inside :func:`as_ctrl_c` (``servo-sim``'s ``main`` runs in it from its first line)
SIGINT, SIGTERM and SIGHUP all raise :class:`KeyboardInterrupt`, so every path that cleans up
after Ctrl-C (a run stopping its nodes, a replay destroying its node, a server shutting down)
serves all three. :func:`received` names the first signal and :func:`exit_code` is the shell's
``128 + signal number``: 130 (SIGINT), 143 (SIGTERM), 129 (SIGHUP).

Code that must take the signal as a flag, not as an exception raised wherever the main thread
happens to be (``servo-sim run``'s supervision loop, the study loop), wraps that part in
:func:`flagged`: the three signals then call one function instead.

A signal ignored when the block is entered stays ignored: ``nohup`` ignores SIGHUP, and a job a
script starts in the background (``cmd &``) has SIGINT ignored.

Once the interpreter exits (after ``main`` returned), the three signals are ignored: Python's
finalization puts back the default action, which would end the process by the signal and lose
the exit code the command decided; its work and cleanup are done by then.
"""

from __future__ import annotations

import atexit
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from servo_sim.errors import INTERRUPTED

#: The signals that stop a command as Ctrl-C does, in that order.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_received: list[int] = []
_exit_guard = False


def received() -> int | None:
    """The first of :data:`SIGNALS` that arrived since :func:`as_ctrl_c` was entered, or None."""
    return _received[0] if _received else None


def name(signum: int | None = None) -> str | None:
    """``"SIGTERM"`` for ``signum`` (default: :func:`received`); None when no signal came."""
    signum = received() if signum is None else signum
    return None if signum is None else signal.Signals(signum).name


def exit_code(signum: int | None = None) -> int:
    """The exit status a shell gives a process ended by ``signum`` (default: :func:`received`;
    Ctrl-C's 130 when none is known): :data:`~servo_sim.errors.INTERRUPTED` (130),
    :data:`~servo_sim.errors.TERMINATED` (143) or :data:`~servo_sim.errors.HUNG_UP` (129)."""
    signum = received() if signum is None else signum
    return INTERRUPTED if signum is None else 128 + int(signum)


def describe(signum: int | None = None) -> str:
    """``"interrupted"`` (Ctrl-C, or no signal known), else ``"interrupted by SIGTERM"``."""
    signum = received() if signum is None else signum
    return "interrupted" if signum in (None, signal.SIGINT) else f"interrupted by {name(signum)}"


def note(signum: int) -> None:
    """Remember ``signum`` as received (for a handler that is not one of this module's)."""
    _received.append(int(signum))


def _raise(signum: int, frame: object) -> None:
    note(signum)
    raise KeyboardInterrupt


def _install(handler: Callable[[int, object], None]) -> dict[int, object]:
    """Set ``handler`` for every signal of :data:`SIGNALS` not ignored; the previous handlers."""
    previous = {}
    for sig in SIGNALS:
        current = signal.getsignal(sig)
        if current is signal.SIG_IGN:
            continue
        signal.signal(sig, handler)
        previous[sig] = current
    return previous


def _restore(previous: dict[int, object]) -> None:
    for sig, handler in previous.items():
        signal.signal(sig, handler)  # type: ignore[arg-type]


def _ignore_while_exiting() -> None:
    """Ignore the signals during the interpreter's finalization (see the module docstring)."""
    if threading.current_thread() is threading.main_thread():
        for sig in SIGNALS:
            signal.signal(sig, signal.SIG_IGN)


@contextmanager
def as_ctrl_c() -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt in the block and are remembered.

    Off the main thread (where no handler can be set) nothing changes. From the interpreter's
    exit on, the signals are ignored (registered once, at the first entry).
    """
    global _exit_guard
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received.clear()
    if not _exit_guard:
        atexit.register(_ignore_while_exiting)
        _exit_guard = True
    previous = _install(_raise)
    try:
        yield
    finally:
        _restore(previous)


@contextmanager
def flagged(on_signal: Callable[[int], None]) -> Iterator[bool]:
    """In the block, SIGINT, SIGTERM and SIGHUP call ``on_signal(signum)`` (and are remembered)
    instead of raising; yields whether the handlers were set (False off the main thread, where
    the caller must poll something else)."""
    if threading.current_thread() is not threading.main_thread():
        yield False
        return

    def handler(signum: int, frame: object) -> None:
        note(signum)
        on_signal(signum)

    previous = _install(handler)
    try:
        yield True
    finally:
        _restore(previous)
