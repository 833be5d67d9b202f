"""The benchmark suite runs end to end (``--quick``); no timing is asserted here."""

from __future__ import annotations

import json

from servo_sim.tools import bench as bench_cli

SECTIONS = ("## 0.", "## 1.", "## 2.", "## 3.", "## 4.", "## 5.", "## 6.", "## 7.", "## 8.")


def test_quick_suite_writes_all_sections(tmp_path):
    parser = __import__("argparse").ArgumentParser()
    bench_cli.add_subparser(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["bench", "--quick", "--out", str(tmp_path)])
    assert args.func(args) == 0
    text = (tmp_path / "BENCHMARKS.md").read_text()
    for heading in SECTIONS:
        assert heading in text, f"missing section {heading}"
    assert "| scenario | this project | alternative | ratio | accuracy |" in text
    assert "## Findings" in text
    assert "FAILED" not in text
    raw = json.loads((tmp_path / "results.json").read_text())
    assert len(raw["sections"]) == len(SECTIONS)
