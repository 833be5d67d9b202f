"""Read ROS 2 parameter files (``node: ros__parameters: ...``) without rclpy, for in-process runs.

Nested mappings flatten to dotted names as rclpy does (``model: {gear_ratio: 81.0}`` becomes
``model.gear_ratio``). Entries under ``/**`` apply to every node; a node's own entry wins.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from motor_sim import fast_yaml
from motor_sim.errors import MotorSimError


class ParameterFileError(MotorSimError, ValueError):
    """A parameter file is malformed; the message names the file and the key."""


def flatten(prefix: str, value: Any, out: dict[str, Any]) -> None:
    """Nested mappings into ``out`` as dotted names, as rclpy reads parameter files."""
    if isinstance(value, Mapping):
        for key, sub in value.items():
            flatten(f"{prefix}.{key}" if prefix else str(key), sub, out)
    else:
        out[prefix] = value


def load_node_parameters(path: str | Path, node_name: str) -> dict[str, Any]:
    """Parameters for ``node_name`` in a ROS 2 parameter file, flattened to dotted names."""
    path = Path(path)
    try:
        doc = fast_yaml.safe_load(path.read_text())
    except OSError as err:
        raise ParameterFileError(f"{path}: cannot read parameter file ({err.strerror})") from err
    except yaml.YAMLError as err:
        raise ParameterFileError(f"{path}: not valid YAML ({err})") from err
    if doc is None:
        return {}
    if not isinstance(doc, Mapping):
        raise ParameterFileError(f"{path}: expected a mapping of node names at the top level")
    params: dict[str, Any] = {}
    for key in ("/**", node_name, f"/{node_name}"):
        entry = doc.get(key)
        if entry is None:
            continue
        if not isinstance(entry, Mapping) or "ros__parameters" not in entry:
            raise ParameterFileError(f"{path}: {key}: expected a 'ros__parameters' mapping")
        flatten("", entry["ros__parameters"] or {}, params)
    return params


def write_node_parameters(path: str | Path, node_name: str, params: Mapping[str, Any]) -> None:
    """Write flat dotted parameters as a ROS 2 parameter file for ``node_name``."""
    nested: dict[str, Any] = {}
    for name, value in params.items():
        node = nested
        *parents, leaf = name.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    Path(path).write_text(yaml.safe_dump({node_name: {"ros__parameters": nested}}, sort_keys=False))
