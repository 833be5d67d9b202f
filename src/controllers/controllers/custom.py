"""A user's own control law, named ``"module:ClassName"``: loaded, checked and described here.

An experiment names it as ``{type: custom, law: "pi_law:PiPosition", path: ".", gains: {...}}``.
The law is a :class:`controllers.base.ControlLaw` subclass whose ``GAINS`` is a frozen
:class:`controllers.base.Gains` dataclass; each gain field has a default (float, int, bool or
str) and may carry ``metadata={"description": ..., "range": (low, high)}`` (see :func:`gain`),
which the controller node declares as the ROS parameter's description and
``FloatingPointRange``. The node and the in-process loop both build the law through
:mod:`controllers.registry`, which calls :func:`load_law`, so a law that cannot be loaded fails
the same way everywhere: one line naming what is wrong (:class:`CustomLawError`).

Where the module comes from: the directory in ``law_path`` (an experiment's ``path:``, relative
to the experiment file) is appended to ``sys.path``, in every process that loads the law; without
it the module must be importable as it is (installed, or on ``PYTHONPATH``).
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import math
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from controllers.base import ControlLaw, Gains
from controllers.errors import ControllersError

#: The controller type of a user's law (its node is ``custom_controller``).
CUSTOM = "custom"
#: ROS parameter naming the law, ``"module:ClassName"``.
LAW = "law"
#: ROS parameter: the directory appended to ``sys.path`` before the import ("" for none).
LAW_PATH = "law_path"
IDENTITY = (LAW, LAW_PATH)
#: The descriptions of the identity parameters.
IDENTITY_TEXTS = {
    LAW: "The law's class, 'module:ClassName' (fixed for a run).",
    LAW_PATH: "Directory appended to sys.path to import the law's module (fixed for a run).",
}
#: Names a gain field may not have: the node's own parameters.
RESERVED = (
    *IDENTITY,
    "signals",
    "signal_topics",
    "plant_node",
    "wait_for_subscribers",
    "wait_for_observers",
    "skip_stale_steps",
    "events",
)
#: Types a gain's default may have (a ROS parameter is typed by its default).
GAIN_TYPES = (bool, int, float, str)


class CustomLawError(ControllersError, ValueError):
    """A custom law cannot be loaded: no such module or class, not a ControlLaw, bad gains."""


def gain(default: Any, description: str = "", low: float | None = None,
         high: float | None = None) -> Any:  # fmt: skip
    """A gain field with its ROS description and (for a float) its declared range
    ``[low, high]``, e.g. ``kp: float = gain(10.0, "proportional gain, V/rad", 0.0, 1e4)``."""
    metadata: dict[str, Any] = {"description": description}
    if low is not None or high is not None:
        metadata["range"] = (-math.inf if low is None else low, math.inf if high is None else high)
    return dataclasses.field(default=default, metadata=metadata)


def reference_of(law_cls: type) -> str:
    """The ``"module:ClassName"`` that names ``law_cls``."""
    return f"{law_cls.__module__}:{law_cls.__qualname__}"


def load_law(reference: Any, path: Any = "") -> type[ControlLaw]:
    """The law class named ``reference`` (``"module:ClassName"``), its module imported with the
    directory ``path`` on ``sys.path``; raises :class:`CustomLawError` naming what is missing."""
    if not isinstance(reference, str) or reference.count(":") != 1:
        raise CustomLawError(f"law: expected 'module:ClassName', got {reference!r}")
    module_name, class_name = reference.split(":")
    if not all(p.isidentifier() for p in module_name.split(".")) or not all(
        p.isidentifier() for p in class_name.split(".")
    ):
        raise CustomLawError(f"law: expected 'module:ClassName', got {reference!r}")
    if not isinstance(path, str):
        raise CustomLawError(f"{LAW_PATH}: expected a directory, got {path!r}")
    entry = ""
    if path:
        directory = Path(path)
        if not directory.is_dir():
            raise CustomLawError(f"law {reference!r}: path {path!r} is not a directory")
        entry = str(directory.resolve())
        if entry not in sys.path:
            sys.path.append(entry)  # appended: the user's module never shadows a library
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as err:
        if err.name is None or not (module_name + ".").startswith(err.name + "."):
            raise  # the user's module itself imports something missing: its traceback helps
        where = f"in {entry} or on sys.path" if entry else "on sys.path (give its directory: path)"
        raise CustomLawError(f"law {reference!r}: no module {err.name!r} {where}") from None
    origin = getattr(module, "__file__", None)
    if entry and origin and not Path(origin).resolve().is_relative_to(entry):
        raise CustomLawError(
            f"law {reference!r}: module {module_name!r} is {origin}, not in {entry} (rename it)"
        )
    law: Any = module
    for part in class_name.split("."):
        law = getattr(law, part, None)
    if law is None:
        raise CustomLawError(f"law {reference!r}: module {module_name!r} has no {class_name!r}")
    if not (isinstance(law, type) and issubclass(law, ControlLaw)):
        raise CustomLawError(
            f"law {reference!r}: {law!r} is not a subclass of controllers.base.ControlLaw"
        )
    if inspect.isabstract(law):
        missing = ", ".join(sorted(law.__abstractmethods__))
        raise CustomLawError(f"law {reference!r}: abstract methods not implemented: {missing}")
    _check_law(reference, law)
    return law


def _check_law(reference: str, law: type[ControlLaw]) -> None:
    """Signals and gains a node can publish and declare."""
    signals = law.SIGNALS
    if not isinstance(signals, tuple) or not all(isinstance(s, str) and s for s in signals):
        raise CustomLawError(f"law {reference!r}: SIGNALS must be a tuple of names")
    if len(set(signals)) != len(signals):
        raise CustomLawError(f"law {reference!r}: SIGNALS has a name twice: {signals}")
    gains = law.GAINS
    if not (isinstance(gains, type) and issubclass(gains, Gains)) or not dataclasses.is_dataclass(
        gains
    ):
        raise CustomLawError(f"law {reference!r}: GAINS must be a Gains dataclass, got {gains!r}")
    for f in dataclasses.fields(gains):
        where = f"law {reference!r}: gain {f.name!r}"
        if f.name in RESERVED:
            raise CustomLawError(f"{where}: the name is the node's own parameter; rename it")
        if not isinstance(f.default, GAIN_TYPES):
            raise CustomLawError(
                f"{where}: needs a default of type float, int, bool or str (a ROS parameter "
                f"is typed by its default), got {f.default!r}"
            )
        if "range" in f.metadata:
            _check_range(where, f)


def _check_range(where: str, f: dataclasses.Field) -> None:
    bounds = f.metadata["range"]
    if not isinstance(f.default, float):
        raise CustomLawError(f"{where}: a range needs a float default, got {f.default!r}")
    ok = (
        isinstance(bounds, tuple | list)
        and len(bounds) == 2
        and all(isinstance(b, int | float) and not isinstance(b, bool) for b in bounds)
        and bounds[0] < bounds[1]
    )
    if not ok:
        raise CustomLawError(f"{where}: range must be (low, high) with low < high, got {bounds!r}")
    if not bounds[0] <= f.default <= bounds[1]:
        raise CustomLawError(f"{where}: default {f.default!r} is outside its range {bounds!r}")


def default_parameters(law: type[ControlLaw], params: Mapping[str, Any]) -> dict[str, Any]:
    """The node's parameters of ``law``: its identity (``law``, ``law_path`` from ``params``)
    and every gain at its default."""
    values: dict[str, Any] = {LAW: params.get(LAW, reference_of(law)),
                              LAW_PATH: params.get(LAW_PATH, "")}  # fmt: skip
    values.update({f.name: f.default for f in dataclasses.fields(law.GAINS)})
    return values


def gains_from_parameters(law: type[ControlLaw], params: Mapping[str, Any]) -> Gains:
    """Validated gains of ``law`` from its node's parameter values (an int for a float gain is
    taken as a float, as a YAML ``2`` for ``2.0``)."""
    floats = {f.name for f in dataclasses.fields(law.GAINS) if isinstance(f.default, float)}
    values = {}
    for name, value in params.items():
        if name in IDENTITY:
            continue
        if name in floats and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        values[name] = value
    return law.GAINS.from_mapping(values)


def gain_ranges(law: type[ControlLaw]) -> dict[str, tuple[float, float]]:
    """Gain -> declared range ``(low, high)``, from the fields' ``metadata["range"]``."""
    return {
        f.name: (float(f.metadata["range"][0]), float(f.metadata["range"][1]))
        for f in dataclasses.fields(law.GAINS)
        if "range" in f.metadata
    }


def gain_descriptions(law: type[ControlLaw]) -> dict[str, str]:
    """Gain -> its ``metadata["description"]`` (where given), plus the identity's texts."""
    texts = dict(IDENTITY_TEXTS)
    for f in dataclasses.fields(law.GAINS):
        if f.metadata.get("description"):
            texts[f.name] = str(f.metadata["description"])
    return texts
