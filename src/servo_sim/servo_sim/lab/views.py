"""The lab's pictures of a model: its bond graph (``servo-sim graph``), the block diagram
derived from its causal strokes (``servo-sim graph --block-diagram``) and its equations.

The drawing is the bond-graph package's own; this only caches each picture by the model file's
path and modification time, so a slider change never redraws and an edited file is redrawn.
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

    def picture(self, model_file: str, view: str) -> Path:
        """The PNG of ``view`` of ``model_file`` (a ``BondGraphError`` for a bad model file)."""
        from motor_sim.bondgraph import load_model, render_png
        from motor_sim.bondgraph.block_diagram import render_block_diagram

        if view not in VIEWS:
            raise ValueError(f"view {view!r}: must be one of {', '.join(VIEWS)}")
        path = _model_path(model_file)
        stamp = f"{path}:{path.stat().st_mtime_ns}"
        key = hashlib.sha1(stamp.encode()).hexdigest()[:12]
        png = self.cache / f"{path.stem}-{view}-{key}.png"
        with self._lock:
            if not png.is_file():
                model = load_model(path)
                png.parent.mkdir(parents=True, exist_ok=True)
                draw = render_block_diagram if view == "block_diagram" else render_png
                draw(model, png)
        return png

    def equations(self, model_file: str) -> str:
        """The derived equations of ``model_file`` as ``servo-sim graph`` prints them."""
        from motor_sim.bondgraph import describe, load_model

        return describe(load_model(_model_path(model_file)))


def _model_path(model_file: str) -> Path:
    path = Path(model_file).expanduser().resolve()
    if not path.is_file():
        raise ValueError(f"model file {model_file!r}: no such file")
    return path
