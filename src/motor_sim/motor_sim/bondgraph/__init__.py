"""Bond graph core: model files, causality assignment (SCAP), state equation derivation, pictures.

Pure Python (sympy, numpy, matplotlib); no ROS imports, so it is usable and testable anywhere.
``render_png`` (matplotlib) is imported on first use, so the nodes do not pay for matplotlib.
"""

from motor_sim.bondgraph.causality import CausalAssignment, StorageCausality, assign_causality
from motor_sim.bondgraph.derive import SymbolicEquations, SymbolicResistor, derive, derive_symbolic
from motor_sim.bondgraph.elements import (
    Bond,
    BondGraphModel,
    Element,
    ElementKind,
    OutputKind,
    OutputSpec,
    ParameterSpec,
    ResistorLaw,
    SourceRole,
)
from motor_sim.bondgraph.errors import BondGraphError, CausalityError, ModelFileError
from motor_sim.bondgraph.model_file import load_model
from motor_sim.bondgraph.report import describe

__all__ = [
    "Bond",
    "BondGraphError",
    "BondGraphModel",
    "CausalAssignment",
    "CausalityError",
    "Element",
    "ElementKind",
    "ModelFileError",
    "OutputKind",
    "OutputSpec",
    "ParameterSpec",
    "ResistorLaw",
    "SourceRole",
    "StorageCausality",
    "SymbolicEquations",
    "SymbolicResistor",
    "assign_causality",
    "derive",
    "derive_symbolic",
    "describe",
    "load_model",
    "render_png",
]


def __getattr__(name: str):
    """Lazy ``render_png``: importing matplotlib costs ~1 s, which only pictures need."""
    if name == "render_png":
        from motor_sim.bondgraph.render import render_png

        return render_png
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
