"""What a study varies: grid and Monte-Carlo specs, parsed and checked before anything runs.

A key is dotted as in an experiment's ``sweep:``: ``plant.model.<name>`` (a model value),
``plant.<setting>`` (a numeric plant setting the batch may vary: ``voltage_max``,
``initial_position``, ``initial_velocity``, ``initial_current``) or
``controllers.0.gains.<gain>``. Every value of every set is drawn here, up front, from the seed,
so how the sets are cut into chunks and where they run cannot change them.
"""

from __future__ import annotations

import itertools
import math
import re
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from motor_sim.plant_settings import SETTINGS_BY_NAME
from servo_sim.errors import ServoSimError
from servo_sim.experiment import Experiment


class StudyError(ServoSimError, ValueError):
    """A study spec, directory or scheduler is unusable; the message names what and why."""


#: Plant settings a batch may vary per set (everything else must be equal across sets).
PLANT_KEYS = ("voltage_max", "initial_position", "initial_velocity", "initial_current")
DISTRIBUTIONS = ("uniform", "normal", "lognormal")

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_DIST = re.compile(rf"^(\w+)\(\s*({_NUMBER})\s*,\s*({_NUMBER})\s*\)$")


@dataclass(frozen=True)
class Parameter:
    """One varied key: ``kind`` says where it goes (``model``, ``plant`` or ``gains``)."""

    key: str
    kind: str
    name: str
    spec: str


@dataclass(frozen=True)
class StudySpec:
    """The varied parameters and how their values are made (``grid`` or ``monte-carlo``)."""

    mode: str
    parameters: tuple[Parameter, ...]
    samples: int
    seed: int | None

    def as_dict(self) -> dict[str, Any]:
        """What study.json records about the spec (enough to redraw every value)."""
        return {
            "mode": self.mode,
            "parameters": [{"key": p.key, "spec": p.spec} for p in self.parameters],
            "samples": self.samples,
            "seed": self.seed,
        }

    @property
    def keys(self) -> list[str]:
        """The varied keys, in the order given (the Parquet parameter columns)."""
        return [p.key for p in self.parameters]


def parameter(exp: Experiment, key: str) -> Parameter:
    """The :class:`Parameter` of a dotted ``key``; raises :class:`StudyError` for keys the
    experiment does not have or the batch cannot vary."""
    parts = key.split(".")
    if len(parts) == 3 and parts[:2] == ["plant", "model"]:
        name = parts[2]
        known = exp.plant_settings.model_values
        if name not in known:
            raise StudyError(f"{key}: unknown model value (known: {', '.join(sorted(known))})")
        return Parameter(key, "model", name, "")
    if len(parts) == 2 and parts[0] == "plant":
        name = parts[1]
        if name not in SETTINGS_BY_NAME:
            raise StudyError(f"{key}: unknown plant setting")
        if name not in PLANT_KEYS:
            raise StudyError(
                f"{key}: the same for every set of a batch (may vary: {', '.join(PLANT_KEYS)})"
            )
        return Parameter(key, "plant", name, "")
    if len(parts) == 4 and parts[0] == "controllers" and parts[2] == "gains":
        if parts[1] != "0" or len(exp.controllers) != 1:
            raise StudyError(f"{key}: studies run one controller, controllers.0")
        gains = exp.controllers[0].gains
        name = parts[3]
        if name not in gains:
            raise StudyError(
                f"{key}: unknown gain of {exp.controllers[0].kind} (known: "
                f"{', '.join(sorted(gains))})"
            )
        if isinstance(gains[name], str | bool):
            raise StudyError(f"{key}: not a numeric gain ({gains[name]!r})")
        return Parameter(key, "gains", name, "")
    raise StudyError(
        f"{key}: expected plant.model.<name>, plant.<setting> or controllers.0.gains.<gain>"
    )


def _split(text: str, what: str) -> tuple[str, str]:
    key, sep, value = text.partition("=")
    if not sep or not key.strip() or not value.strip():
        raise StudyError(f"{what} {text!r}: expected KEY=VALUE")
    return key.strip(), value.strip()


def _float(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise StudyError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise StudyError(f"{where}: {text!r} is not finite")
    return value


def grid_values(spec: str, key: str) -> np.ndarray:
    """``START:STOP:N`` (N points, both ends included) or ``V1,V2,...`` as float64."""
    where = f"--grid {key}={spec}"
    if ":" in spec:
        parts = spec.split(":")
        if len(parts) != 3:
            raise StudyError(f"{where}: expected START:STOP:N")
        start, stop = _float(parts[0], where), _float(parts[1], where)
        try:
            n = int(parts[2])
        except ValueError:
            raise StudyError(f"{where}: N {parts[2]!r} is not an integer") from None
        if n < 1:
            raise StudyError(f"{where}: empty range (N = {n})")
        if n > 1 and start == stop:
            raise StudyError(f"{where}: empty range (START == STOP with N = {n})")
        return np.linspace(start, stop, n)
    values = [_float(v, where) for v in spec.split(",") if v.strip()]
    if not values:
        raise StudyError(f"{where}: empty range")
    return np.array(values, dtype=np.float64)


def check_distribution(spec: str, key: str) -> tuple[str, float, float]:
    """``uniform(A,B)`` (A < B), ``normal(MU,SIGMA)`` or ``lognormal(MU,SIGMA)`` (SIGMA > 0;
    lognormal's MU, SIGMA are those of the underlying normal, as numpy's)."""
    where = f"--monte-carlo {key}={spec}"
    match = _DIST.match(spec.replace(" ", ""))
    if not match:
        raise StudyError(
            f"{where}: expected one of uniform(A,B), normal(MU,SIGMA), lognormal(MU,SIGMA)"
        )
    name, a, b = match.group(1), float(match.group(2)), float(match.group(3))
    if name not in DISTRIBUTIONS:
        raise StudyError(
            f"{where}: unknown distribution {name!r} (known: {', '.join(DISTRIBUTIONS)})"
        )
    if name == "uniform" and not a < b:
        raise StudyError(f"{where}: uniform needs A < B")
    if name != "uniform" and not b > 0.0:
        raise StudyError(f"{where}: {name} needs SIGMA > 0")
    return name, a, b


def parse_spec(
    exp: Experiment,
    grid: Sequence[str] = (),
    monte_carlo: Sequence[str] = (),
    samples: int | None = None,
    seed: int | None = None,
) -> StudySpec:
    """The study spec of the command line's ``--grid`` or ``--monte-carlo`` options."""
    if bool(grid) == bool(monte_carlo):
        raise StudyError("give either --grid KEY=START:STOP:N ... or --monte-carlo KEY=DIST ...")
    params = []
    for text in grid or monte_carlo:
        key, value = _split(text, "--grid" if grid else "--monte-carlo")
        p = parameter(exp, key)
        if grid:
            grid_values(value, key)
        else:
            check_distribution(value, key)
        params.append(Parameter(p.key, p.kind, p.name, value))
    keys = [p.key for p in params]
    if len(set(keys)) != len(keys):
        raise StudyError(f"a key is given twice: {keys}")
    if grid:
        if samples is not None:
            raise StudyError("--samples is for --monte-carlo (a grid has N1 x N2 x ... sets)")
        n = math.prod(len(grid_values(p.spec, p.key)) for p in params)
        return StudySpec("grid", tuple(params), n, None)
    if samples is None or samples < 1:
        raise StudyError(f"--samples: expected a number of sets >= 1, got {samples!r}")
    return StudySpec("monte-carlo", tuple(params), int(samples), 0 if seed is None else int(seed))


def spec_from_dict(exp: Experiment, data: dict[str, Any]) -> StudySpec:
    """The spec study.json recorded (checked again against the experiment)."""
    options = [f"{p['key']}={p['spec']}" for p in data["parameters"]]
    if data["mode"] == "grid":
        return parse_spec(exp, grid=options)
    return parse_spec(exp, monte_carlo=options, samples=data["samples"], seed=data["seed"])


def draw_values(spec: StudySpec) -> dict[str, np.ndarray]:
    """Key -> the value of every set (length ``spec.samples``), in set order.

    Grid: the cartesian product in the order the keys were given, the last key varying fastest.
    Monte-Carlo: one PCG64 stream from the seed, keys drawn one after the other, N values each.
    """
    if spec.mode == "grid":
        axes = [grid_values(p.spec, p.key) for p in spec.parameters]
        combos = np.array(list(itertools.product(*axes)), dtype=np.float64)
        return {p.key: combos[:, i].copy() for i, p in enumerate(spec.parameters)}
    rng = np.random.Generator(np.random.PCG64(spec.seed))
    out = {}
    for p in spec.parameters:
        name, a, b = check_distribution(p.spec, p.key)
        if name == "uniform":
            out[p.key] = rng.uniform(a, b, spec.samples)
        elif name == "normal":
            out[p.key] = rng.normal(a, b, spec.samples)
        else:
            out[p.key] = rng.lognormal(a, b, spec.samples)
    return out
