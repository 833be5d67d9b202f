"""A ``servo-sim exec-interrupt`` command whose Ctrl-C lands while a string is exec'd, as it
does while a dataclass or a rosbags message class is made (``--reraise``: main catches it).

Run as ``python -m exec_interrupt``, as the tests run ``python -m servo_sim.cli``: CPython's
``-m`` path is the one that ends the process by SIGINT after such a KeyboardInterrupt.
"""

from __future__ import annotations

import argparse
import os
import signal
import time
from typing import Any


def add_subparser(subparsers: Any) -> None:
    """Add ``exec-interrupt`` (what ``servo_sim.cli.MODULE_COMMANDS`` calls)."""
    p = subparsers.add_parser("exec-interrupt", help="Ctrl-C inside exec()")
    p.add_argument("--reraise", action="store_true", help="let main catch the KeyboardInterrupt")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """SIGINT to this process from inside an exec'd string; caught here unless ``--reraise``."""
    scope = {"os": os, "signal": signal, "time": time}
    try:
        exec("os.kill(os.getpid(), signal.SIGINT)\ntime.sleep(30)", scope)
    except KeyboardInterrupt:
        if args.reraise:
            raise
    return 0


if __name__ == "__main__":  # python -m exec_interrupt [--reraise]: servo-sim with this command
    import sys

    from servo_sim import cli

    cli.MODULE_COMMANDS["exec-interrupt"] = "exec_interrupt"  # this file, imported by name
    sys.argv = ["servo-sim", "exec-interrupt", *sys.argv[1:]]
    sys.exit(cli.main())
