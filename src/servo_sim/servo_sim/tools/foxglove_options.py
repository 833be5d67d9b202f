"""The ``--foxglove [PORT]`` and ``--foxglove-host`` options, apart from the bridge itself so
that ``servo-sim run`` parses them without importing the bridge."""

from __future__ import annotations

from typing import Any

from servo_sim.cli_options import port

DEFAULT_PORT = 8765
LOOPBACK = "127.0.0.1"


def add_argument(parser: Any) -> None:
    """``--foxglove [PORT]`` and ``--foxglove-host`` on a subcommand."""
    parser.add_argument(
        "--foxglove",
        nargs="?",
        type=port,
        const=DEFAULT_PORT,
        default=None,
        metavar="PORT",
        help=f"serve the run to Foxglove/Lichtblick on ws://{LOOPBACK}:PORT "
        f"(default port {DEFAULT_PORT})",
    )
    parser.add_argument(
        "--foxglove-host",
        default=LOOPBACK,
        help=f"address the Foxglove bridge binds to (default {LOOPBACK}; others warn)",
    )
