"""Names of the laws, their gain classes, and the names their signals carry on topics and in CSV.

Pure Python: the in-process loop and the ROS nodes build laws from the same table. A user's
own law (``custom``, :mod:`controllers.custom`) is named by its parameters ``law`` and
``law_path``, so the functions taking ``params`` take them for it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from controllers import custom
from controllers.arsmc import Arsmc, ArsmcGains
from controllers.base import ControlLaw, GainError, Gains
from controllers.bond_graph import BondGraphGains, BondGraphLaw, model_signals
from controllers.lti import Lti, LtiGains
from controllers.pid import Pid, PidGains
from controllers.smc import Smc, SmcGains

LAWS: dict[str, tuple[type[ControlLaw], type[Gains]]] = {
    "pid": (Pid, PidGains),
    "smc": (Smc, SmcGains),
    "arsmc": (Arsmc, ArsmcGains),
    "lti": (Lti, LtiGains),
    "bond_graph": (BondGraphLaw, BondGraphGains),
}

#: Gains whose ``None`` ("choose automatically") is written as 0.0 in ROS parameters.
AUTO_WHEN_ZERO = ("tracking_time_constant", "inertia_estimate_initial")

#: Law signal -> the name it has as a topic (``/<node>/<name>``) and as a CSV column.
SIGNAL_NAMES = {
    "r": "reference",
    "y": "measurement",
    "e": "error",
    "e_dot": "error_rate",
    "p": "p_term",
    "i": "i_term",
    "d": "d_term",
    "s": "sliding_surface",
    "J_hat": "inertia_estimate",
    "J_hat_dot": "inertia_estimate_rate",
    "u_a": "u_a",
    "u_s1": "u_s1",
    "u_s2": "u_s2",
    "u_unsat": "command_unsaturated",
    "u": "command",
}

#: Signals published by default: the command itself is already on /motor/voltage_command, and
#: r and y are the reference and the measurement, recorded anyway.
DEFAULT_SIGNALS = ("e", "e_dot", "p", "i", "d", "s", "J_hat", "u_a", "u_s1", "u_s2")


def default_signals(kind: str, params: Mapping[str, Any] | None = None) -> dict[str, str]:
    """Law signal -> published name of what a ``kind`` controller publishes by default, in the
    law's order (the order of the names in ``/<node>/signals``). A bond-graph controller
    publishes every output of its model (``params`` names the model) under its own name."""
    law_cls, _ = law_kind(kind, params)
    if kind == "bond_graph":
        gains = gains_from_parameters(kind, params or {})
        return {s: s for s in model_signals(gains)}
    if kind == custom.CUSTOM:  # all but r, y and u (recorded anyway), known ones renamed
        return {s: SIGNAL_NAMES.get(s, s) for s in law_cls.SIGNALS if s not in ("r", "y", "u")}
    return {s: SIGNAL_NAMES[s] for s in law_cls.SIGNALS if s in DEFAULT_SIGNALS}


def signal_names(law: ControlLaw) -> dict[str, str]:
    """Law signal -> published name for every signal ``law`` has (its own name if unmapped)."""
    if isinstance(law, BondGraphLaw):
        return {s: s for s in law.SIGNALS}
    return signal_names_of(type(law))


#: Allowed range of each numeric gain as declared to ROS (the law's own validate() adds the
#: strict and relational checks: c > 0, u_min < u_max, J_min <= J_hat(0) <= J_max ...).
GAIN_RANGES = {
    "kp": (0.0, 1e9),
    "ki": (0.0, 1e9),
    "kd": (0.0, 1e9),
    "derivative_time_constant": (0.0, 10.0),
    "tracking_time_constant": (0.0, 1e6),
    "tach_constant": (0.0, 1e6),
    "c": (0.0, 1e9),
    "k": (0.0, 1e9),
    "k_s": (0.0, 1e9),
    "gamma": (0.0, 1e12),
    "inertia": (0.0, 1e9),
    "inertia_min": (0.0, 1e9),
    "inertia_max": (0.0, 1e9),
    "inertia_estimate_initial": (0.0, 1e9),
    "boundary_width": (0.0, 1e9),
    "substeps": (1.0, 1e6),
}


def law_kind(
    kind: str, params: Mapping[str, Any] | None = None
) -> tuple[type[ControlLaw], type[Gains]]:
    """The law and gain classes of ``kind`` (pid, smc, arsmc, lti, bond_graph, or custom: the
    class ``params["law"]`` names, imported with ``params["law_path"]`` on sys.path)."""
    if kind == custom.CUSTOM:
        params = params or {}
        law_cls = custom.load_law(params.get(custom.LAW), params.get(custom.LAW_PATH, ""))
        names = list(signal_names_of(law_cls).values())
        if len(set(names)) != len(names):
            raise custom.CustomLawError(
                f"law {params.get(custom.LAW)!r}: SIGNALS {law_cls.SIGNALS} publish a name "
                f"twice ({names}; {SIGNAL_NAMES} are renamed)"
            )
        return law_cls, law_cls.GAINS
    try:
        return LAWS[kind]
    except KeyError:
        raise GainError(
            f"controller type {kind!r}: must be one of {sorted([*LAWS, custom.CUSTOM])}"
        ) from None


def signal_names_of(law_cls: type[ControlLaw]) -> dict[str, str]:
    """:func:`signal_names` of a law class that is not a bond-graph law."""
    return {s: SIGNAL_NAMES.get(s, s) for s in law_cls.SIGNALS}


def default_gains(kind: str, params: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The default gains of ``kind`` as ROS parameter values (None written as 0.0); for a
    custom law also its ``law`` and ``law_path`` (from ``params``)."""
    if kind == custom.CUSTOM:
        return custom.default_parameters(law_kind(kind, params)[0], params or {})
    _, gains_cls = law_kind(kind)
    values = {}
    for f in dataclasses.fields(gains_cls):
        value = f.default
        values[f.name] = 0.0 if value is None else value
    return values


def gain_values(params: Mapping[str, Any]) -> dict[str, Any]:
    """ROS-style gain values as the gain classes take them: 0.0 -> automatic (None) where
    allowed, integers -> floats."""
    values = dict(params)
    for name in AUTO_WHEN_ZERO:
        if values.get(name) == 0.0:
            values[name] = None
    for name, value in values.items():
        if isinstance(value, int) and not isinstance(value, bool):
            values[name] = float(value)
    return values


def gains_from_parameters(kind: str, params: Mapping[str, Any]) -> Gains:
    """Validated gains of ``kind`` from ROS-style values (0.0 means automatic where allowed)."""
    if kind == custom.CUSTOM:
        return custom.gains_from_parameters(law_kind(kind, params)[0], params)
    _, gains_cls = law_kind(kind)
    return gains_cls.from_mapping(gain_values(params))


def make_law(kind: str, params: Mapping[str, Any]) -> ControlLaw:
    """A law of ``kind`` with gains from ``params``."""
    law_cls, _ = law_kind(kind, params)
    return law_cls(gains_from_parameters(kind, params))


def gain_ranges(kind: str, params: Mapping[str, Any] | None = None) -> Mapping[str, tuple]:
    """Gain -> the range declared to ROS: :data:`GAIN_RANGES`, or a custom law's own (its gain
    fields' ``metadata["range"]``)."""
    if kind == custom.CUSTOM:
        return custom.gain_ranges(law_kind(kind, params)[0])
    return GAIN_RANGES


def gain_descriptions(kind: str, params: Mapping[str, Any] | None = None) -> dict[str, str]:
    """Per-gain descriptions read from the gain class's numpydoc ``Attributes`` section (for a
    custom law, its fields' ``metadata["description"]`` first)."""
    law_cls, gains_cls = law_kind(kind, params)
    out = _attribute_texts(gains_cls)
    if kind == custom.CUSTOM:
        out.update(custom.gain_descriptions(law_cls))
    return out


def _attribute_texts(gains_cls: type[Gains]) -> dict[str, str]:
    """The numpydoc ``Attributes`` section of a gain class, name -> text."""
    doc = gains_cls.__doc__ or ""
    lines = doc.splitlines()
    out: dict[str, str] = {}
    names: list[str] = []
    text: list[str] = []
    starts = [i for i, ln in enumerate(lines) if ln.strip() == "Attributes"]
    for line in lines[starts[0] + 2 :] if starts else []:
        if line.startswith("    ") and not line.startswith("        ") and line.strip():
            for n in names:
                out[n] = " ".join(text)
            names = [n.strip() for n in line.split(",")]
            text = []
        elif line.strip():
            text.append(line.strip())
    for n in names:
        out[n] = " ".join(text)
    return out
