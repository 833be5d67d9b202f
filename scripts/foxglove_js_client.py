"""A manual check of the Foxglove bridge with the viewers' own protocol library.

No Foxglove or Lichtblick build can be had offline here, so this connects the next best
thing: ``@foxglove/ws-protocol``'s ``FoxgloveClient`` (npm, pinned in
``scripts/foxglove_js/package.json``) on Node's WebSocket, offering ``foxglove.sdk.v1``, to a
looping ``servo-sim replay --foxglove`` of a 1 s PID run, and checks that the CDR payloads it
receives on /joint_states are the bag's, one after the other. Needs node >= 20 and npm:

    npm ci --prefix scripts/foxglove_js   # or npm install
    .venv/bin/python scripts/foxglove_js_client.py
"""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

from mcap.reader import make_reader

from servo_sim.experiment import load_experiments
from servo_sim.orchestration.domains import reserve_domain
from servo_sim.paths import config_dir
from servo_sim.sim.in_process import run_in_process

HERE = Path(__file__).resolve().parent / "foxglove_js"
COUNT = 1500


def main() -> int:
    if shutil.which("node") is None or not (HERE / "node_modules").is_dir():
        print(f"needs node and `npm install --prefix {HERE}`", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp, reserve_domain() as domain:
        (exp,) = load_experiments(
            config_dir() / "experiments" / "pid_speed_ki_sweep.yaml",
            {"duration": 1.0, "sweep": None},
        )
        run_in_process(exp, Path(tmp) / "run", progress=False)
        bag = Path(tmp) / "run" / "bag"
        (mcap_file,) = bag.glob("*.mcap")
        with mcap_file.open("rb") as f:
            recorded = [
                m.data.hex() for _, c, m in make_reader(f).iter_messages(topics=["/joint_states"])
            ]
        replay = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "servo_sim.cli",
                "replay",
                str(bag),
                "--topics",
                "joint_states",
                "--loop",
                "--foxglove",
                "0",
            ],
            env=domain.environment(),
            stderr=subprocess.PIPE,
            text=True,
        )
        try:
            line = ""
            while not line.startswith("Foxglove bridge on "):
                line = replay.stderr.readline()
                if not line and replay.poll() is not None:
                    print("replay ended before its bridge started", file=sys.stderr)
                    return 1
            url = line.split()[3]
            node = subprocess.run(
                ["node", "--experimental-websocket", str(HERE / "check.js"), url, str(COUNT)],
                capture_output=True,
                text=True,
                timeout=120,
                check=False,
            )
        finally:
            replay.send_signal(signal.SIGINT)
            replay.wait(timeout=60)
    if node.returncode != 0:
        print(node.stderr.strip(), file=sys.stderr)
        return 1
    lines = node.stdout.split()
    header = json.loads(lines[0])
    payloads = lines[1:]
    if len(payloads) != COUNT:
        print(f"{len(payloads)} payloads, not {COUNT}", file=sys.stderr)
        return 1
    first = recorded.index(payloads[0])
    same = payloads == [recorded[(first + n) % len(recorded)] for n in range(len(payloads))]
    versions = subprocess.run(["node", "--version"], capture_output=True, text=True).stdout.strip()
    print(json.dumps(header))
    print(
        f"node {versions}, {len(payloads)} payloads from bag index {first}: "
        f"{'equal to the bag' if same else 'DIFFERENT from the bag'}"
    )
    return 0 if same else 1


if __name__ == "__main__":
    raise SystemExit(main())
