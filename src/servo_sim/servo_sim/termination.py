"""SIGTERM and SIGHUP end a command the way Ctrl-C does, and the command can say which it was.

``timeout``, CI runners, systemd and docker stop a process with SIGTERM, and a closed terminal
sends SIGHUP. Inside :func:`as_ctrl_c` (``servo-sim``'s ``main`` runs in it from its first line)
SIGINT, SIGTERM and SIGHUP all raise :class:`KeyboardInterrupt`, so every path that cleans up
after Ctrl-C (a run stopping its nodes, a replay destroying its node, a server shutting down)
serves all three. Only the first signal raises; later ones are noted while that cleanup runs.
:func:`received` names the first signal and :func:`exit_code` is the shell's
``128 + signal number``: 130 (SIGINT), 143 (SIGTERM), 129 (SIGHUP).

Code that must take the signal as a flag, not as an exception raised wherever the main thread
happens to be (``servo-sim run``'s supervision loop, the study loop), wraps that part in
:func:`flagged`: the three signals then call one function instead.

A signal ignored when the block is entered stays ignored: ``nohup`` ignores SIGHUP, and a job a
script starts in the background (``cmd &``) has SIGINT ignored.

When the block is the whole process (``servo-sim``'s ``main`` called as the program), the
three signals are ignored from its end on: the command's work and cleanup are done and its exit
code decided. Restoring Python's handler there would turn a late Ctrl-C into a KeyboardInterrupt
outside any ``try`` (a traceback, and the process killed by SIGINT: exit -2), and the
interpreter's finalization itself puts back the default action (killed by the signal, exit -2 or
-15, during the seconds a loaded machine takes to finalize ~1600 modules). An ignored signal
keeps the exit code the command returned, and so does a KeyboardInterrupt the command caught
(:func:`_keep_exit_code`: CPython would otherwise end the process by SIGINT when that
KeyboardInterrupt had passed through an ``exec`` of a string).
"""

from __future__ import annotations

import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager

from servo_sim.errors import INTERRUPTED

#: The signals that stop a command as Ctrl-C does, in that order.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

_received: list[int] = []
#: the standard streams that were a terminal when :func:`as_ctrl_c` was entered
_terminal_fds: list[int] = []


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
    if signum == signal.SIGHUP:
        _leave_terminal()


def _leave_terminal() -> None:
    """After SIGHUP the terminal is usually gone and every write to it fails (EIO): a closed
    terminal window otherwise turned the last message of a cleanly stopped run into a traceback
    and exit 1. Output that went to a terminal goes to /dev/null from here on (pipes and files
    are left alone), as ``nohup`` would have arranged. (A hung-up terminal no longer answers
    ``isatty``: the streams are the ones found at the start.)"""
    for fd in _terminal_fds:
        try:
            null = os.open(os.devnull, os.O_WRONLY)
            os.dup2(null, fd)
            os.close(null)
        except OSError:
            continue


def _raise(signum: int, frame: object) -> None:
    """The first signal raises KeyboardInterrupt; later ones are only noted, so the cleanup it
    started runs to its end (each step is bounded) and no second KeyboardInterrupt can escape
    the handler that catches the first."""
    first = not _received
    note(signum)
    if first:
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


def _keep_exit_code() -> None:
    """Make the process end with the code ``main`` returns, also after a caught KeyboardInterrupt.

    CPython 3.11 marks a KeyboardInterrupt that propagates out of an ``exec()`` or ``eval()``
    of a string as unhandled even when a caller catches it, and then ends the process by SIGINT
    (exit -2, nothing printed) instead of with its exit code. Strings are exec'd all the time:
    every dataclass and namedtuple, and rosbags' generated message classes for each bag it opens
    (each loop of ``replay --loop``), so a Ctrl-C landing in one made a clean exit a -2.
    """
    import ctypes

    try:
        flag = ctypes.c_int.in_dll(ctypes.pythonapi, "_Py_UnhandledKeyboardInterrupt")
    except (AttributeError, ValueError):  # another interpreter, or the flag moved (3.12+)
        return
    flag.value = 0


def _restore(previous: dict[int, object]) -> None:
    """Put ``previous`` back; a signal arriving meanwhile is dropped (its outcome is decided)."""
    while True:
        try:
            for sig, handler in previous.items():
                signal.signal(sig, handler)  # type: ignore[arg-type]
            return
        except KeyboardInterrupt:
            continue


@contextmanager
def as_ctrl_c(whole_process: bool = False) -> Iterator[None]:
    """SIGINT, SIGTERM and SIGHUP raise KeyboardInterrupt in the block (the first of them; a
    signal :func:`flagged` took counts as that first) and are remembered.

    ``whole_process``: the block is the program; on leaving it the signals are ignored until
    the process ends (see the module docstring), else the previous handlers are put back. Off
    the main thread (where no handler can be set) nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _received.clear()
    _terminal_fds[:] = [fd for fd in (1, 2) if os.isatty(fd)]
    previous = _install(_raise)
    try:
        yield
    finally:
        _restore(dict.fromkeys(previous, signal.SIG_IGN) if whole_process else previous)
        if whole_process:
            _keep_exit_code()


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
