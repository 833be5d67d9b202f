"""Pass/fail criteria of a study: bounds on the metrics of ``servo-sim metrics``.

In an experiment file, ``criteria: {overshoot: {max: 10.0}, inertia_error_relative: {max_abs:
0.1}}``; on the command line ``--criterion overshoot<=10`` (``<=``, ``>=``, ``|x|<=``). A metric
that is None for a set (never settled, no overshoot defined) fails its criterion.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from servo_sim.analysis.metrics import METRIC_UNITS
from servo_sim.study.spec import StudyError

BOUNDS = ("max", "min", "max_abs")
#: Metrics that are labels (strings), not numbers.
LABEL_METRICS = ("quantity", "output_unit", "controller", "step_note", "error_source", "error_unit")
_CLI = re.compile(r"^(\|)?(\w+)(\|)?\s*(<=|>=)\s*(\S+)$")


@dataclass(frozen=True)
class Criterion:
    """``metric`` (or its absolute value for ``max_abs``) against ``limit``."""

    metric: str
    bound: str
    limit: float

    def holds(self, value: Any) -> bool:
        """Whether a set's metric value meets the criterion (None fails)."""
        if value is None or (isinstance(value, float) and math.isnan(value)):
            return False
        if self.bound == "max":
            return value <= self.limit
        if self.bound == "min":
            return value >= self.limit
        return abs(value) <= self.limit

    @property
    def text(self) -> str:
        """The criterion as the command line writes it."""
        if self.bound == "max_abs":
            return f"|{self.metric}|<={self.limit:g}"
        return f"{self.metric}{'<=' if self.bound == 'max' else '>='}{self.limit:g}"


def _numeric_metric(name: str, where: str) -> None:
    if name not in METRIC_UNITS or name in LABEL_METRICS:
        numeric = sorted(k for k in METRIC_UNITS if k not in LABEL_METRICS)
        raise StudyError(f"{where}: unknown metric {name!r} (known: {', '.join(numeric)})")


def _limit(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise StudyError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def from_experiment(raw: Mapping[str, Any], source: str) -> list[Criterion]:
    """The ``criteria:`` mapping of an experiment file."""
    spec = raw.get("criteria")
    if spec is None:
        return []
    if not isinstance(spec, Mapping):
        raise StudyError(f"{source}: criteria: expected a mapping metric: {{max: V}}")
    out = []
    for metric, bounds in spec.items():
        where = f"{source}: criteria.{metric}"
        _numeric_metric(str(metric), where)
        if not isinstance(bounds, Mapping) or not bounds:
            raise StudyError(f"{where}: expected {{max: V}}, {{min: V}} or {{max_abs: V}}")
        for bound, value in bounds.items():
            if bound not in BOUNDS:
                raise StudyError(f"{where}.{bound}: unknown bound (allowed: {', '.join(BOUNDS)})")
            out.append(Criterion(str(metric), bound, _limit(value, f"{where}.{bound}")))
    return out


def from_cli(texts: Sequence[str]) -> list[Criterion]:
    """``--criterion`` options: ``METRIC<=V``, ``METRIC>=V`` or ``|METRIC|<=V``."""
    out = []
    for text in texts:
        where = f"--criterion {text}"
        match = _CLI.match(text.replace(" ", ""))
        if not match or bool(match.group(1)) != bool(match.group(3)):
            raise StudyError(f"{where}: expected METRIC<=V, METRIC>=V or |METRIC|<=V")
        absolute, metric, op, value = match.group(1), match.group(2), match.group(4), match.group(5)
        _numeric_metric(metric, where)
        try:
            limit = _limit(float(value), where)
        except ValueError:
            raise StudyError(f"{where}: {value!r} is not a number") from None
        if absolute and op != "<=":
            raise StudyError(f"{where}: |METRIC| takes <= only")
        out.append(
            Criterion(metric, "max_abs" if absolute else ("max" if op == "<=" else "min"), limit)
        )
    return out


def as_dicts(criteria: Sequence[Criterion]) -> list[dict[str, Any]]:
    """What study.json records."""
    return [{"metric": c.metric, "bound": c.bound, "limit": c.limit} for c in criteria]


def from_dicts(data: Sequence[Mapping[str, Any]]) -> list[Criterion]:
    """The criteria study.json recorded."""
    return [Criterion(d["metric"], d["bound"], float(d["limit"])) for d in data]


def judge(criteria: Sequence[Criterion], metrics: Mapping[str, Any]) -> tuple[bool, str]:
    """(passed, the failed criteria joined by ``;``)."""
    failed = [c.text for c in criteria if not c.holds(metrics.get(c.metric))]
    return not failed, ";".join(failed)
