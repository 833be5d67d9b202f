"""motor_sim.fast_yaml: libyaml's parser gives what PyYAML's Python parser gives, on every
shipped file and on broken ones (the located errors depend on the marks)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from motor_sim import fast_yaml
from servo_sim.paths import config_dir

FILES = sorted(config_dir().rglob("*.yaml"))


def _lines(node: yaml.Node | None) -> list[tuple[str, int, int]]:
    """Every node's tag, style, line and column, depth first."""
    if node is None:
        return []
    style = getattr(node, "style", None) or None  # plain: None from Python, "" from libyaml
    out = [(node.tag, style, node.start_mark.line, node.start_mark.column)]
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            out += _lines(key) + _lines(value)
    elif isinstance(node, yaml.SequenceNode):
        for item in node.value:
            out += _lines(item)
    return out


def test_the_c_parser_is_used_here() -> None:
    """The speed this module is for: PyYAML here is built with libyaml."""
    assert fast_yaml.SafeLoader is yaml.CSafeLoader


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(config_dir())))
def test_same_document_and_marks_as_the_python_parser(path: Path) -> None:
    text = path.read_text()
    assert fast_yaml.safe_load(text) == yaml.safe_load(text)
    assert _lines(fast_yaml.compose(text)) == _lines(yaml.compose(text, Loader=yaml.SafeLoader))


@pytest.mark.parametrize(
    "text",
    ["a: [1, 2\nb: 3\n", "a: 1\n  b: 2\n", "- a\nb: c\n", "a: 'open\n"],
)
def test_broken_yaml_fails_on_the_same_line(text: str) -> None:
    with pytest.raises(yaml.MarkedYAMLError) as python:
        yaml.compose(text, Loader=yaml.SafeLoader)
    with pytest.raises(yaml.MarkedYAMLError) as fast:
        fast_yaml.compose(text)
    assert fast.value.problem_mark.line == python.value.problem_mark.line
