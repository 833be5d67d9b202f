"""The shipped Foxglove layout plots what the runs record: every series path of each tab
resolves, in a bag of the scenario the tab shows, to a finite number in every message."""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from servo_sim.experiment import load_experiments
from servo_sim.paths import config_dir
from servo_sim.sim.in_process import run_in_process
from servo_sim.tools.foxglove_bridge import layout_files

TAB_SCENARIO = {
    "Fig 10 PID speed": "pid_speed_ki_sweep.yaml",
    "Fig 14 ARSMC tracking": "arsmc_general.yaml",
    "Figs 17/18 ARSMC motor": "arsmc_motor.yaml",
    "State": "arsmc_motor.yaml",
    "Command": "arsmc_motor.yaml",
}


def _paths(node) -> list[str]:
    if isinstance(node, dict):
        if node.get("panelType") == "Plot":
            return [p["value"] for p in node["config"]["paths"]]
        return [v for child in node.values() for v in _paths(child)]
    if isinstance(node, list):
        return [v for child in node for v in _paths(child)]
    return []


def _resolve(msg, fields: str) -> float:
    for name, index in re.findall(r"\.?(\w+)(?:\[(\d+)\])?", fields):
        msg = getattr(msg, name)
        if index:
            msg = msg[int(index)]
    return float(msg)


@pytest.mark.parametrize("tab", list(TAB_SCENARIO))
def test_every_plotted_path_resolves_in_the_scenarios_bag(tab: str, tmp_path: Path) -> None:
    (layout_file,) = layout_files()
    layout = json.loads(layout_file.read_text())
    (content,) = [t["content"] for t in layout["content"]["tabs"] if t["title"] == tab]
    exp = load_experiments(
        config_dir() / "experiments" / TAB_SCENARIO[tab], {"duration": 0.05, "sweep": None}
    )[0]
    result = run_in_process(exp, tmp_path / "run", progress=False)
    (mcap_file,) = result.bag.glob("*.mcap")
    with mcap_file.open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics = {c.topic for c in reader.get_summary().channels.values()}
        paths = _paths(content)
        assert paths
        for path in paths:
            topic = max((t for t in topics if path.startswith(t + ".")), key=len, default=None)
            assert topic is not None, f"{tab}: {path} names no recorded topic ({sorted(topics)})"
            values = [
                _resolve(m, path[len(topic) :])
                for _, _, _, m in reader.iter_decoded_messages(topics=[topic])
            ]
            assert values and all(math.isfinite(v) for v in values), f"{tab}: {path}"
