"""``servo-sim bench [--quick] [--out DIR]``: the benchmark suite in the checkout's ``bench/``.

The suite lives in the repository (``bench/`` next to ``src/``), not in the installed package:
the checkout root is found from this file (``src/servo_sim/servo_sim/tools/bench.py`` ->
three levels up), exactly as :mod:`servo_sim.paths` finds ``config/``. The suite runs as
``python -m bench.runner`` in a child process with the root as working directory and on
``PYTHONPATH``, and with ``OPENBLAS_NUM_THREADS=1`` (set before numpy loads, which this process
cannot do any more: with OpenBLAS threads on a loaded 2-core machine every tiny ``expm`` or LU
costs milliseconds, which would measure the BLAS thread pool instead of the code).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[4]
BENCH_DIR = REPO_ROOT / "bench"


def bench_command(quick: bool, out: str | None) -> list[str]:
    """The command line of the suite's child process."""
    argv = [sys.executable, "-m", "bench.runner"]
    if quick:
        argv.append("--quick")
    if out:
        argv += ["--out", str(Path(out).resolve())]
    shown = "servo-sim bench" + (" --quick" if quick else "") + (f" --out {out}" if out else "")
    return [*argv, "--command", shown]


def _cmd_bench(args: argparse.Namespace) -> int:
    if not (BENCH_DIR / "runner.py").is_file():
        print(f"servo-sim bench: no benchmark suite at {BENCH_DIR} (needs a checkout)",
              file=sys.stderr)  # fmt: skip
        return 2
    env = dict(os.environ)
    env["OPENBLAS_NUM_THREADS"] = "1"
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, [env.get("PYTHONPATH")])])
    return subprocess.run(bench_command(args.quick, args.out), cwd=REPO_ROOT, env=env).returncode


def add_subparser(subparsers) -> argparse.ArgumentParser:
    """Add ``bench`` to ``servo-sim``'s subparsers; ``args.func(args)`` returns the exit code."""
    bench = subparsers.add_parser(
        "bench", help="run the benchmark suite and write BENCHMARKS.md and the raw JSON"
    )
    bench.add_argument("--quick", action="store_true", help="tiny sizes, all sections (< 90 s)")
    bench.add_argument(
        "--out",
        default=None,
        help="directory for BENCHMARKS.md and results.json "
        "(default: BENCHMARKS.md at the repository root and bench/results.json)",
    )
    bench.set_defaults(func=_cmd_bench)
    return bench


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry point: ``python -m servo_sim.tools.bench [--quick] [--out DIR]``."""
    parser = argparse.ArgumentParser(prog="servo-sim")
    add_subparser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["bench", *(sys.argv[1:] if argv is None else argv)])
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
