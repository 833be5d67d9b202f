"""YAML loading that remembers where each key came from, so errors can name file, key and line."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from motor_sim import fast_yaml
from servo_sim.errors import ServoSimError


class ConfigError(ServoSimError, ValueError):
    """A configuration file is malformed: names the file, the key path and the line."""

    def __init__(self, path: str | Path, key: str, message: str, line: int | None = None) -> None:
        self.path = str(path)
        self.key = key
        self.line = line
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {key}: {message}" if key else f"{where}: {message}")


class LocatedYaml:
    """A parsed YAML document plus the line of every key path (1-based)."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        try:
            text = self.path.read_text()
        except OSError as err:
            raise ConfigError(path, "", f"cannot read file ({err.strerror})") from err
        try:
            node = fast_yaml.compose(text)
            self.data = fast_yaml.safe_load(text)
        except yaml.YAMLError as err:
            mark = getattr(err, "problem_mark", None)
            line = mark.line + 1 if mark is not None else None
            problem = getattr(err, "problem", None) or str(err)
            raise ConfigError(path, "", f"not valid YAML: {problem}", line) from err
        self._lines: dict[tuple[Any, ...], int] = {}
        if node is not None:
            self._index(node, ())

    @classmethod
    def from_data(cls, data: Any, path: str | Path) -> LocatedYaml:
        """A document given as data, not read from a file: errors name ``path`` and the key,
        without a line; relative paths in it are relative to ``path``'s directory."""
        doc = cls.__new__(cls)
        doc.path = Path(path)
        doc.data = data
        doc._lines = {}
        return doc

    def _index(self, node: yaml.Node, key: tuple[Any, ...]) -> None:
        self._lines[key] = node.start_mark.line + 1
        if isinstance(node, yaml.MappingNode):
            for k, v in node.value:
                sub = (*key, k.value)
                self._lines[sub] = k.start_mark.line + 1
                self._index(v, sub)
                self._lines[sub] = k.start_mark.line + 1
        elif isinstance(node, yaml.SequenceNode):
            for i, v in enumerate(node.value):
                self._index(v, (*key, i))

    def line(self, key: tuple[Any, ...]) -> int | None:
        """Line of ``key`` or of its nearest present parent."""
        while key and key not in self._lines:
            key = key[:-1]
        return self._lines.get(key)

    def error(self, key: tuple[Any, ...], message: str) -> ConfigError:
        """A ConfigError at ``key`` (a tuple path such as ``("source", "voltage", "type")``)."""
        dotted = ".".join(str(k) if not isinstance(k, int) else f"[{k}]" for k in key)
        return ConfigError(self.path, dotted.replace(".[", "["), message, self.line(key))
