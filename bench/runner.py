"""Run the benchmark suite and write BENCHMARKS.md plus the raw numbers as JSON.

``python -m bench.runner [--quick] [--out DIR]`` from the repository root (``servo-sim bench``
runs this in a child process with ``OPENBLAS_NUM_THREADS=1``, see README.md).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import math
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from bench import (
    batch_sweep,
    end_to_end,
    lockstep,
    nonlinear,
    offline,
    realtime,
    recorder,
    scaling,
    study_scaling,
)
from bench.common import BENCH_DIR, ROOT, Row, Section, machine

SECTIONS = (end_to_end, offline, batch_sweep, lockstep, realtime, recorder, scaling, nonlinear,
            study_scaling)
KEYS = {"end_to_end": "end_to_end", "offline": "offline", "nonlinear": "nonlinear",
        "batch_sweep": "batch", "lockstep": "lockstep", "realtime": "realtime",
        "recorder": "recorder", "scaling": "scaling", "study_scaling": "study"}  # fmt: skip
COLUMNS = ("scenario", "this project", "alternative", "ratio", "accuracy")


def run_all(
    quick: bool, log=print, only: set[str] | None = None, previous: dict | None = None
) -> tuple[list[Section], dict[str, float]]:
    """Every section in order; a section that fails is reported with its error, not skipped.

    With ``only``, the other sections are taken from ``previous`` (a results.json) unchanged.
    """
    sections, times = [], {}
    for module in SECTIONS:
        name = module.__name__.rsplit(".", 1)[-1]
        key = KEYS[name]
        if only and key not in only and previous and key in previous["sections"]:
            old = previous["sections"][key]
            sec = Section(key, old["title"], [Row(*c) for c in old["rows"]],
                          old.get("findings", []), old.get("notes", []), old["raw"])  # fmt: skip
            sections.append(sec)
            times[key] = previous["info"].get("section_seconds", {}).get(key, 0.0)
            continue
        t0 = time.perf_counter()
        try:
            sec = module.run(quick)
        except Exception as err:
            sec = Section(name, f"{name} (FAILED)")
            sec.rows.append(Row(name, "failed", "—", "—", f"{type(err).__name__}: {err}"[:300]))
            sec.raw = {"error": traceback.format_exc()}
        times[sec.key] = time.perf_counter() - t0
        log(f"bench: {sec.title}: {times[sec.key]:.1f} s")
        sections.append(sec)
    return sections, times


def _table(rows: list[Row]) -> list[str]:
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(c.replace("|", "\\|") if "\\|" not in c else c
                                for c in r.cells()) + " |" for r in rows]  # fmt: skip
    return lines


def soak_section(path: Path | None = None) -> list[str]:
    """The soak run of ``scripts/soak.py`` (bench/soak.json), when it has been made."""
    path = path or Path(__file__).resolve().parent / "soak.json"
    if not path.is_file():
        return []
    s = json.loads(path.read_text())
    rss = "; ".join(
        f"{node} {s['rss_kib_first'][node] / 1024:.0f} -> {s['rss_kib_last'][node] / 1024:.0f} MiB"
        for node in s["rss_kib_first"])
    return [
        "## Soak: 1e6 lockstep steps through ROS (`scripts/soak.py`)", "",
        "| steps | wall time | steps/s | /joint_states in the bag | every step recorded | "
        "memory (resident, after the first 10 % -> end) |",
        "|---|---|---|---|---|---|",
        f"| {s['steps']} | {s['wall_time_s']:.0f} s | {s['steps_per_s']:.0f} | "
        f"{s['joint_states_in_bag']} | {s['every_step_recorded']} | {rss} |", "",
        f"- Open-loop inertia model at 1 kHz (plant, voltage source, recorder); bag "
        f"{s['bag_bytes'] / 2**20:.0f} MiB; run exit code {s['exit_code']}, recording complete "
        f"{s['recording_complete']}. Raw samples in bench/soak.json.",
        "- The first soak showed the recorder growing by about 290 bytes per message (950 MiB "
        "over the run) under rclpy's `spin_until_future_complete`; it now spins with "
        "`spin_once` and stays flat.", "",
    ]


def render(sections: list[Section], info: dict[str, Any], findings: list[str]) -> str:
    """The Markdown report."""
    v = info["machine"]["versions"]
    out = [
        "# Benchmarks",
        "",
        f"- **Machine:** {info['machine']['cpu']}, {info['machine']['cores']} cores, "
        f"{info['machine']['platform']}; load average at start "
        f"{info['machine']['load_average_1min_at_start']}",
        f"- **Software:** Python {info['machine']['python']}, "
        + ", ".join(f"{k} {val}" for k, val in v.items())
        + f", {info['machine']['rmw']}, git {info['machine']['git']}",
        f"- **Date:** {info['date']}",
        f"- **Command:** `{info['command']}` ({'quick' if info['quick'] else 'full'} suite, "
        f"{info['total_seconds']:.0f} s)",
        "- **Environment:** suite process with OPENBLAS_NUM_THREADS=1 (ROS child processes "
        "without it); the machine is a shared VM with noisy neighbours, so absolute "
        "times are noisy and every figure is a ratio against an alternative measured in the "
        "same run.",
        "",
        "Ratios: \"Nx faster\" is the alternative's time over this project's; for rates, this "
        "project's rate over the alternative's.",
        "",
    ]
    for sec in sections:
        out += [f"## {sec.title}", "", *_table(sec.rows), ""]
        out += [f"- {n}" for n in sec.notes]
        out.append("")
    out += soak_section()
    out += ["## Findings", ""]
    out += [f"- {f}" for f in findings]
    out.append("")
    return "\n".join(out)


def _clean(obj: Any) -> Any:
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if hasattr(obj, "item"):
        return _clean(obj.item())
    return obj


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="bench.runner", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="tiny sizes (< 90 s)")
    parser.add_argument("--out", default=None,
                        help="directory for BENCHMARKS.md and results.json "
                             "(default: BENCHMARKS.md in the repository, bench/results.json)")
    parser.add_argument("--command", default=None, help="command line to record in the header")
    parser.add_argument("--only", default="",
                        help="comma-separated section keys to re-run; the others are read from "
                             "the existing results.json (end_to_end,offline,nonlinear,batch,"
                             "lockstep,realtime,recorder,scaling,study)")  # fmt: skip
    args = parser.parse_args(argv)
    if args.out:
        out_md, out_json = Path(args.out) / "BENCHMARKS.md", Path(args.out) / "results.json"
        Path(args.out).mkdir(parents=True, exist_ok=True)
    else:
        out_md, out_json = ROOT / "BENCHMARKS.md", BENCH_DIR / "results.json"
    t0 = time.perf_counter()
    info: dict[str, Any] = {
        "machine": machine(),
        "date": dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": args.command or "servo-sim bench" + (" --quick" if args.quick else ""),
        "quick": args.quick,
        "env": {"OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS")},
    }
    only = {k for k in args.only.split(",") if k}
    previous = json.loads(out_json.read_text()) if only and out_json.exists() else None
    sections, times = run_all(args.quick, lambda m: print(m, file=sys.stderr, flush=True),
                              only, previous)  # fmt: skip
    info["total_seconds"] = time.perf_counter() - t0
    if previous:
        info["total_seconds"] = sum(times.values())
        info["rerun_sections"] = sorted(only)
        info["date"] = previous["info"]["date"] + f" (sections {args.only} re-run {info['date']})"
    info["section_seconds"] = times
    from bench.findings import findings

    text = render(sections, info, findings(sections))
    out_md.write_text(text)
    raw = {"info": info, "sections": {s.key: {"title": s.title, "raw": s.raw,
                                              "rows": [r.cells() for r in s.rows],
                                              "notes": s.notes, "findings": s.findings}
                                      for s in sections}}  # fmt: skip
    out_json.write_text(json.dumps(_clean(raw), indent=1, default=str))
    print(f"wrote {out_md} and {out_json} ({info['total_seconds']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
