"""YAML parsing through libyaml's C parser where PyYAML was built with it (about 12x the pure
Python parser on the project's files: a run loads several), the same safe types either way.

Composed nodes keep their marks (line and column) for located errors, as with the Python parser.
"""

from __future__ import annotations

from typing import Any

import yaml

#: The safe loader class used: ``yaml.CSafeLoader`` if available, else ``yaml.SafeLoader``.
SafeLoader: type = getattr(yaml, "CSafeLoader", yaml.SafeLoader)


def safe_load(text: str) -> Any:
    """The document of ``text`` as plain Python values (``yaml.safe_load``)."""
    return yaml.load(text, Loader=SafeLoader)


def compose(text: str) -> yaml.Node | None:
    """The node tree of ``text``, with marks (``yaml.compose``)."""
    return yaml.compose(text, Loader=SafeLoader)
