"""Fuzzing of the file readers: mutated experiment and model files either load or raise the
package's own located error (ConfigError, BondGraphError), never anything else."""

from __future__ import annotations

import contextlib
import copy
import math
import re
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import HealthCheck, Phase, example, given, settings
from hypothesis import strategies as st

from motor_sim.bondgraph import BondGraphError, derive, load_model
from servo_sim.experiment import load_experiments
from servo_sim.experiment.located_yaml import ConfigError

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / "config"
EXPERIMENT_DIR = CONFIG / "experiments"
SERVO_SIM = Path(sys.executable).parent / "servo-sim"  # the venv running the tests


def _absolute_references(text: str) -> str:
    """The experiment text with ``model:``, ``parameters:`` and a bond-graph controller's
    ``model_file:`` made absolute paths."""

    def absolute(match: re.Match) -> str:
        return f"{match[1]}{(EXPERIMENT_DIR / match[2]).resolve()}"

    return re.sub(r"(?m)^((?:model|parameters| +model_file): *)(\S+)", absolute, text)


EXPERIMENTS = {
    p.name: _absolute_references(p.read_text()) for p in sorted(EXPERIMENT_DIR.glob("*.yaml"))
}
MODELS = {p.name: p.read_text() for p in sorted((CONFIG / "models").glob("*.yaml"))}

wrong_value = st.one_of(
    st.text(max_size=12),
    st.lists(st.integers(-5, 5) | st.text(max_size=3), max_size=3),
    st.dictionaries(st.text(max_size=6), st.integers(-5, 5) | st.text(max_size=3), max_size=2),
    st.floats(-1e300, -1e-300),
    st.sampled_from([math.nan, math.inf, -math.inf, 1e300, -1.0, 0, -1, True, None, 10**30]),
    st.integers(),
)


def _paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append((*prefix, k))
            out.extend(_paths(v, (*prefix, k)))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            out.append((*prefix, i))
            out.extend(_paths(v, (*prefix, i)))
    return out


def _parent(data: Any, path: tuple) -> Any:
    for part in path[:-1]:
        data = data[part]
    return data


@st.composite
def structural_mutation(draw: st.DrawFn, text: str) -> tuple[str, str]:
    """Valid YAML with one key deleted, one value of a wrong type, or one unknown key."""
    data = copy.deepcopy(yaml.safe_load(text))
    paths = _paths(data)
    kind = draw(st.sampled_from(["delete", "replace", "insert"]))
    if kind == "insert":
        containers = [p for p in [(), *paths] if isinstance(_parent(data, (*p, 0)), dict)]
        where = draw(st.sampled_from(containers))
        target = _parent(data, (*where, 0))
        name = draw(st.text(min_size=1, max_size=8).filter(lambda k: k not in target))
        target[name] = draw(wrong_value)
    else:
        path = draw(st.sampled_from(paths))
        parent = _parent(data, path)
        if kind == "delete":
            del parent[path[-1]]
        else:
            parent[path[-1]] = draw(wrong_value)
    return kind, yaml.safe_dump(data, sort_keys=False, allow_unicode=True)


@st.composite
def text_mutation(draw: st.DrawFn, text: str) -> tuple[str, str]:
    """The text truncated, with random characters inserted, or with a line duplicated."""
    kind = draw(st.sampled_from(["truncate", "junk", "duplicate"]))
    if kind == "truncate":
        return kind, text[: draw(st.integers(0, len(text)))]
    if kind == "junk":
        at = draw(st.integers(0, len(text)))
        junk = draw(
            st.text(min_size=1, max_size=6)
            | st.sampled_from([":", "- ", "{", "]", "\t", "&a", "*a", "!!python/none", "\n  x: 1"])
        )
        return kind, text[:at] + junk + text[at:]
    lines = text.splitlines(keepends=True)
    i = draw(st.integers(0, len(lines) - 1))
    changed = lines[i] if draw(st.booleans()) else re.sub(r":.*", ": 7", lines[i])
    return kind, "".join([*lines[: i + 1], changed, *lines[i + 1 :]])


def mutated(sources: dict[str, str]) -> st.SearchStrategy[tuple[str, str, str]]:
    """(source file name, mutation kind, mutated text)."""
    return st.sampled_from(sorted(sources)).flatmap(
        lambda name: (structural_mutation(sources[name]) | text_mutation(sources[name])).map(
            lambda kt: (name, *kt)
        )
    )


@contextlib.contextmanager
def _written(text: str, suffix: str = ".yaml") -> Iterator[Path]:
    """``text`` in a file of its own temporary directory, removed afterwards (``tmp_path`` is
    per test, not per hypothesis example)."""
    with tempfile.TemporaryDirectory(prefix="fuzz_files_") as directory:
        path = Path(directory) / f"mutant{suffix}"
        path.write_text(text, encoding="utf-8")
        yield path


def _edit(name: str, old: str, new: str) -> tuple[str, str, str]:
    text = EXPERIMENTS[name]
    assert old in text
    return name, "replace", text.replace(old, new)


# Shrunk generated failures, kept as explicit examples so every run re-checks them.
KNOWN_FAILURES = {
    "profile_type_list": _edit("open_loop_step.yaml", "type: step", "type: []"),
    "controller_type_list": _edit("pid_speed_ki_sweep.yaml", "type: pid", "type: []"),
    "inertia_bounds_one_value": _edit("arsmc_motor.yaml", "[0.5, 1.5]}", "[1.5]}"),
    "inertia_bounds_number": _edit("arsmc_motor.yaml", "[0.5, 1.5]}", "2.0}"),
    "inertia_bounds_string": _edit("arsmc_motor.yaml", "[0.5, 1.5]}", "ab}"),
    "sweep_through_a_string": _edit(
        "pid_speed_ki_sweep.yaml",
        "controllers:\n  - type: pid",
        "controllers:\n  - x\n  - type: pid",
    ),
}


def _with_known_failures(test):
    for case in KNOWN_FAILURES.values():
        test = example(case=case)(test)
    return test


# No shrink phase: the known failures above are already small, and shrinking new ones through
# the file system takes tens of seconds.
@settings(
    max_examples=150,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
)
@given(case=mutated(EXPERIMENTS))
@_with_known_failures
def test_mutated_experiment_loads_or_raises_located_config_error(
    case: tuple[str, str, str],
) -> None:
    _name, kind, text = case
    with _written(text) as path:
        _loads_or_raises_located_error(path, kind)


def _loads_or_raises_located_error(path: Path, kind: str) -> None:
    try:
        load_experiments(path)
    except ConfigError as err:
        message = str(err)
        assert message.startswith(f"{path}:" if err.line is not None else f"{path}: ")
        if err.line is not None:
            assert message.startswith(f"{path}:{err.line}: ")
        if err.key:
            assert f": {err.key}: " in message
        if kind in ("delete", "replace", "insert"):
            # The YAML is valid, so the problem is at a key (or a missing top-level section).
            assert err.key or "missing 'source'" in message, message
    # Anything else (KeyError, TypeError, yaml errors ...) fails the test by escaping.


def test_shipped_experiments_load_from_the_rewritten_text() -> None:
    for text in EXPERIMENTS.values():
        with _written(text) as path:
            assert load_experiments(path)


EMPTY_OUTPUTS = re.sub(r"(?ms)^outputs:\n.*?\n\n", "outputs: {}\n\n", MODELS["inertia.yaml"])


@settings(
    max_examples=120,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
    phases=[Phase.explicit, Phase.reuse, Phase.generate],
)
@given(case=mutated(MODELS))
@example(case=("inertia.yaml", "replace", EMPTY_OUTPUTS))  # a shrunk generated failure
def test_mutated_model_loads_or_raises_bond_graph_error(case: tuple[str, str, str]) -> None:
    _name, _kind, text = case
    with _written(text) as path:
        try:
            model = load_model(path)
            derive(model)
        except BondGraphError:
            pass


CLI_CASES = {
    "missing_duration": lambda t: re.sub(r"(?m)^duration:.*\n", "", t),
    "unknown_key": lambda t: t + "colour: blue\n",
    "truncated": lambda t: t[: len(t) // 2] + "{unclosed: [",
    "string_gain": lambda t: t.replace("kp: 1.0", "kp: one"),
    "negative_duration": lambda t: re.sub(r"(?m)^duration:.*$", "duration: -1.0", t),
    "controller_type_list": lambda t: t.replace("type: pid", "type: []"),  # a known failure
}


@pytest.mark.parametrize("case", sorted(CLI_CASES))
def test_cli_reports_a_malformed_experiment_in_one_line(case: str, tmp_path: Path) -> None:
    text = CLI_CASES[case](EXPERIMENTS["pid_speed_ki_sweep.yaml"])
    path = tmp_path / "mutant.yaml"
    path.write_text(text, encoding="utf-8")
    done = subprocess.run(
        [str(SERVO_SIM), "run", str(path), "--out", str(tmp_path / "out"), "--in-process"],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2, done.stderr
    assert "Traceback" not in done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1, done.stderr
    assert str(path) in lines[0]


def test_servo_sim_entry_point_exists() -> None:
    assert SERVO_SIM.is_file(), f"{SERVO_SIM}: no servo-sim console script beside {sys.executable}"
