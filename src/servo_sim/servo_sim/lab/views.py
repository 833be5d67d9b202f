"""The lab's pictures of a model: its bond graph (``servo-sim graph``), the block diagram
derived from its causal strokes (``servo-sim graph --block-diagram``) and its equations.

The drawing is the bond-graph package's own; this only caches each picture (and the
equations) by the model file's path and modification time, so a slider change never redraws
and an edited file is redrawn.
The paths come from the catalog (:func:`servo_sim.lab.catalog.model_path`), never a request.
"""

from __future__ import annotations

import hashlib
import threading
from pathlib import Path

#: view name -> what is drawn.
VIEWS = ("bond_graph", "block_diagram")


class ModelViews:
    """Pictures and equations of model files, drawn once into ``cache``."""

    def __init__(self, cache: Path) -> None:
        self.cache = cache
        self._lock = threading.Lock()
        self._equations: dict[str, str] = {}

    def picture(self, path: Path, view: str) -> Path:
        """The PNG of ``view`` of the model file ``path`` (a ``BondGraphError`` for a bad one)."""
        from motor_sim.bondgraph import load_model, render_png
        from motor_sim.bondgraph.block_diagram import render_block_diagram

        if view not in VIEWS:
            raise ValueError(f"view {view!r}: must be one of {', '.join(VIEWS)}")
        png = self.cache / f"{path.stem}-{view}-{_stamp(path)}.png"
        with self._lock:
            if not png.is_file():
                model = load_model(path)
                png.parent.mkdir(parents=True, exist_ok=True)
                draw = render_block_diagram if view == "block_diagram" else render_png
                draw(model, png)
        return png

    def equations(self, path: Path) -> str:
        """The derived equations of the model file ``path`` as ``servo-sim graph`` prints them."""
        from motor_sim.bondgraph import describe, load_model

        key = _stamp(path)
        text = self._equations.get(key)
        if text is None:  # derived outside the lock: the pictures are drawn under it
            text = self._equations[key] = describe(load_model(path))
        return text


def _stamp(path: Path) -> str:
    """A short key of ``path`` and its modification time (an edited file is drawn again)."""
    stamp = f"{path}:{path.stat().st_mtime_ns}"
    return hashlib.sha1(stamp.encode()).hexdigest()[:12]
