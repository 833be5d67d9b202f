"""Where the shipped configuration lives: the checkout's ``config/`` (editable install) or the
``share/`` directory of a colcon install."""

from __future__ import annotations

import sys
from pathlib import Path

_CHECKOUT_CONFIG = Path(__file__).resolve().parents[3] / "config"


def config_dir() -> Path:
    """The directory holding ``models/``, ``experiments/`` and the parameter files."""
    if _CHECKOUT_CONFIG.is_dir():
        return _CHECKOUT_CONFIG
    return Path(sys.prefix) / "share" / "servo_sim" / "config"
