"""Studies: the same results file for any chunking, worker count and executor; resume; errors."""

from __future__ import annotations

import csv
import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest
import yaml
from study_probe import blas_threads_variable, modules_after_a_chunk

from servo_sim import blas_threads, cli, paths
from servo_sim.analysis.export import CONTROLLER_SIGNALS
from servo_sim.analysis.loaded_run import load_run, run_metrics
from servo_sim.study import executors, runner, store
from servo_sim.study.chunks import ChunkTask, base_experiment
from servo_sim.study.loopback import loopback_cluster
from servo_sim.study.runner import StudyRequest, run_study
from servo_sim.study.sets import EXPORTED_SIGNALS
from servo_sim.study.spec import draw_values, parse_spec

ARSMC = paths.config_dir() / "experiments" / "arsmc_motor.yaml"
#: Figs 14/15: the ARSMC on the general model with Coulomb friction (the scalar loop's).
GENERAL = paths.config_dir() / "experiments" / "arsmc_general.yaml"
MC = ("plant.model.load_inertia=uniform(0,0.004)", "controllers.0.gains.k_s=normal(50,10)")
N = 7


@pytest.fixture(scope="module", autouse=True)
def _resource_tracker() -> None:
    """multiprocessing's resource tracker, which the first local pool starts, lives as long as
    this process: started by a module fixture, it is no test's leftover process (a test that
    started the first pool of its pytest worker failed the leftover check)."""
    from multiprocessing import resource_tracker

    resource_tracker.ensure_running()


def _study(out: Path, **kw) -> Path:
    req = StudyRequest(
        experiment=ARSMC,
        out=out,
        monte_carlo=MC,
        samples=N,
        seed=11,
        duration=0.05,
        criteria=("iae<=0.0088465",),
        progress=False,
        **kw,
    )
    result = run_study(req)
    assert not result.interrupted and result.n_sets == N
    return out / store.RESULTS


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The study on two local workers in chunks of 3."""
    return _study(tmp_path_factory.mktemp("ref") / "study", chunk_size=3, workers=2)


def test_rows_are_the_sets_and_the_criteria(reference):
    table = pq.read_table(reference)
    assert table.column("set_id").to_pylist() == list(range(N))
    base = base_experiment(str(ARSMC), (("duration", 0.05),))
    values = draw_values(parse_spec(base, monte_carlo=MC, samples=N, seed=11))
    for key, drawn in values.items():
        np.testing.assert_array_equal(table.column(key).to_numpy(), drawn)
    iae = table.column("iae").to_numpy()
    assert np.all(np.isfinite(iae)) and iae.min() < 0.0088465 < iae.max()  # both verdicts occur
    assert table.column("passed").to_pylist() == [bool(v <= 0.0088465) for v in iae]


def test_one_worker_and_chunks_of_one_give_the_same_bytes(reference, tmp_path):
    again = _study(tmp_path / "study", chunk_size=1, workers=1)
    assert again.read_bytes() == reference.read_bytes()


def test_loopback_dask_cluster_gives_the_same_bytes(reference, tmp_path):
    with loopback_cluster(tmp_path / "cluster", workers=2) as address:
        assert address.startswith("tcp://127.0.0.1:")
        on_dask = _study(tmp_path / "study", chunk_size=2, scheduler=address)
    assert on_dask.read_bytes() == reference.read_bytes()
    record = store.read_record(tmp_path / "study")
    assert record["executor"] == {"kind": "dask", "workers": 2, "address": address}


def test_row_metrics_equal_the_replayed_runs_metrics(reference, capsys):
    study = reference.parent
    row = pq.read_table(reference).slice(4, 1).to_pylist()[0]
    assert cli.main(["sweep", str(study), "--replay-set", "4"]) == 0
    assert "set 4" in capsys.readouterr().out
    metrics = run_metrics(load_run(study / "replays" / "set-4"))
    for key, value in metrics.items():
        if isinstance(value, float):
            assert math.isclose(row[key], value, rel_tol=1e-8, abs_tol=1e-10), key
        else:
            assert row[key] == value, key


def _cli(*args: str) -> subprocess.CompletedProcess:
    """``servo-sim ARGS`` as a user runs it (its own process)."""
    command = [sys.executable, "-m", "servo_sim.cli", *args]
    return subprocess.run(command, capture_output=True, text=True, timeout=600)


def _experiment_copy(source: Path, path: Path, values: dict) -> Path:
    """``source`` written to ``path`` with dotted keys set (``plant.model.coulomb_friction``)
    and its model and parameter files named by absolute path: a single run of one set."""
    data = yaml.safe_load(source.read_text())
    for key in ("model", "parameters"):
        if key in data:
            data[key] = str((source.parent / data[key]).resolve())
    for dotted, value in values.items():
        *parents, last = dotted.split(".")
        node = data
        for part in parents:
            node = node[int(part)] if isinstance(node, list) else node[part]
        node[last] = value
    path.write_text(yaml.safe_dump(data))
    return path


def _single_run(experiment: Path, out: Path) -> tuple[dict, dict]:
    """(summary.json's metrics, run.json) of ``servo-sim run EXPERIMENT --in-process``."""
    done = _cli("run", str(experiment), "--in-process", "--out", str(out), "--no-progress")
    assert done.returncode == 0, done.stderr
    summary = json.loads((out / "summary.json").read_text())
    return summary["metrics"], json.loads((out / "run.json").read_text())


def test_a_friction_grid_of_figs_14_15_runs_and_each_row_is_its_single_run(tmp_path):
    """The paper's own Fig 14 scenario studied over its Coulomb friction (the batch refused it
    at set 0): every set runs through the in-process loop, and the row at 1.5 N m is
    ``servo-sim run --in-process`` of the experiment at 1.5 N m, metric for metric, exactly
    (the same loop on the same experiment: no round-off between them)."""
    out = tmp_path / "study"
    grid = "plant.model.coulomb_friction=1.0:2.0:3"
    done = _cli("sweep", str(GENERAL), "--grid", grid, "--out", str(out), "--no-progress")
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"wrote {out / store.RESULTS}: 3 sets: 3 passed"), done.stdout
    record = store.read_record(out)
    assert record["engines"] == {"batch": 0, "scalar": 3}
    assert (record["chunk_size"], record["chunks"]) == (1, 3)  # 20 s sets: one a chunk
    rows = pq.read_table(out / store.RESULTS).to_pylist()
    assert [r["plant.model.coulomb_friction"] for r in rows] == [1.0, 1.5, 2.0]
    row = rows[1]
    copy = _experiment_copy(
        GENERAL, tmp_path / "at_1.5.yaml", {"plant.model.coulomb_friction": 1.5}
    )
    metrics, run = _single_run(copy, tmp_path / "run")
    assert len(metrics) > 20 and metrics["iae"] is not None
    assert {k: row[k] for k in metrics} == metrics
    assert (row["rejected_commands"], row["clamped_commands"]) == (
        run["rejected_commands"],
        run["clamped_commands"],
    )
    assert rows[0]["iae"] != row["iae"] != rows[2]["iae"]  # the friction did vary


def test_a_grid_of_batch_and_scalar_loop_sets_equals_their_single_runs(tmp_path, capsys):
    """Zero friction is the batch's, 1.5 N m the loop's: both in one grid, chunked two ways,
    give the same bytes, and each row is its set's single in-process run (exactly for the loop;
    to the batch's round-off, its composed substep map, for the batch)."""
    grid = ("plant.model.coulomb_friction=0,1.5", "controllers.0.gains.k_s=10,15")
    results = []
    for chunk_size, workers in ((3, 2), (1, 1)):
        out = tmp_path / f"study-{chunk_size}"
        req = StudyRequest(
            experiment=GENERAL,
            out=out,
            grid=grid,
            duration=0.5,
            chunk_size=chunk_size,
            workers=workers,
            progress=False,
        )
        run_study(req)
        results.append((out / store.RESULTS).read_bytes())
    assert results[0] == results[1]
    rows = pq.read_table(tmp_path / "study-1" / store.RESULTS).to_pylist()
    assert [r["engine"] for r in rows] == ["batch", "batch", "scalar", "scalar"]
    for row in rows:
        values = {
            "duration": 0.5,
            "plant.model.coulomb_friction": row["plant.model.coulomb_friction"],
            "controllers.0.gains.k_s": row["controllers.0.gains.k_s"],
        }
        copy = _experiment_copy(GENERAL, tmp_path / f"set-{row['set_id']}.yaml", values)
        out = tmp_path / f"run-{row['set_id']}"
        assert cli.main(["run", str(copy), "--in-process", "--out", str(out), "--no-progress"]) == 0
        capsys.readouterr()
        metrics = json.loads((out / "summary.json").read_text())["metrics"]
        if row["engine"] == "scalar":
            assert {k: row[k] for k in metrics} == metrics, row["set_id"]
            continue
        for key, value in metrics.items():
            if isinstance(value, float):
                assert math.isclose(row[key], value, rel_tol=1e-9, abs_tol=1e-12), key
            else:
                assert row[key] == value, key
    assert cli.main(["sweep", str(tmp_path / "study-1"), "--replay-set", "3"]) == 0
    replayed = run_metrics(load_run(tmp_path / "study-1" / "replays" / "set-3"))
    assert {k: rows[3][k] for k in replayed} == replayed  # a loop set's replay: the same run


def test_a_study_applies_the_experiments_events_as_its_runs_do(tmp_path):
    """A gain change at t = 0.02 s: the batch steps no such event, and a study used to run the
    sets in it anyway, without the change. Now they run through the loop, as single runs."""
    events = [
        {"t": 0.02, "kind": "parameter", "node": "arsmc_controller", "name": "k_s", "value": 5.0}
    ]
    source = _experiment_copy(ARSMC, tmp_path / "gain_event.yaml", {"duration": 0.05})
    data = yaml.safe_load(source.read_text())
    source.write_text(yaml.safe_dump({**data, "events": events}))
    out = tmp_path / "study"
    done = _cli("sweep", str(source), "--grid", "controllers.0.gains.k=5,15", "--out", str(out),
                "--workers", "1", "--no-progress")  # fmt: skip
    assert done.returncode == 0, done.stderr
    rows = pq.read_table(out / store.RESULTS).to_pylist()
    for row in rows:
        k = row["controllers.0.gains.k"]
        copy = _experiment_copy(source, tmp_path / f"k_{k}.yaml", {"controllers.0.gains.k": k})
        metrics, _ = _single_run(copy, tmp_path / f"run-{k}")
        assert {key: row[key] for key in metrics} == metrics, k


@pytest.mark.parametrize(
    ("experiment", "mc"),
    [(ARSMC, MC), (GENERAL, ("plant.model.coulomb_friction=uniform(1,2)",))],
    ids=["batch", "scalar loop"],
)
def test_worker_path_does_not_import_rclpy(experiment, mc):
    base = base_experiment(str(experiment), (("duration", 0.01),))
    spec = parse_spec(base, monte_carlo=mc, samples=2, seed=1)
    task = ChunkTask(
        str(experiment), (("duration", 0.01),), spec.parameters, 0, draw_values(spec), ()
    )
    with executors.local(1) as (pool, _):
        loaded = pool.submit(modules_after_a_chunk, task).result(timeout=300)
    assert "servo_sim" in loaded and "numpy" in loaded
    assert "rclpy" not in loaded


def test_workers_get_one_blas_thread_and_the_caller_keeps_its_environment(monkeypatch):
    monkeypatch.delenv(blas_threads.VARIABLE, raising=False)
    with executors.local(1) as (pool, _):
        assert pool.submit(blas_threads_variable).result(timeout=300) == "1"
    assert blas_threads.VARIABLE not in os.environ


def test_worker_signal_names_are_the_exported_ones():
    assert tuple(name for name, _ in CONTROLLER_SIGNALS) == EXPORTED_SIGNALS


INTERRUPTED_SETS, INTERRUPTED_CHUNK = 100, 2
SWEEP = [
    sys.executable,
    "-m",
    "servo_sim.cli",
    "sweep",
    str(ARSMC),
    "--monte-carlo",
    MC[0],
    "--samples",
    str(INTERRUPTED_SETS),
    "--duration",
    "0.1",
    "--chunk-size",
    str(INTERRUPTED_CHUNK),
    "--workers",
    "2",
    "--no-progress",
]


#: The same kind of study through the scalar loop: 100 sets of the friction model, the two of
#: zero friction in the batch (a chunk of its own), the other 98 in the loop (0.5 s each, so a
#: chunk takes about as long as one of SWEEP's).
SCALAR_SWEEP = [
    *SWEEP[:4],
    str(GENERAL),
    "--grid",
    "plant.model.coulomb_friction=0:2:50",
    "--grid",
    "controllers.0.gains.k_s=10,15",
    "--duration",
    "0.5",
    *SWEEP[11:],
]
SWEEPS = {"batch": SWEEP, "scalar loop": SCALAR_SWEEP}


@pytest.fixture(scope="module")
def uninterrupted(request, tmp_path_factory) -> tuple[list[str], Path]:
    """A sweep command and the results.parquet of its study run without an interrupt."""
    sweep = SWEEPS[request.param]
    whole = tmp_path_factory.mktemp("whole") / "study"
    subprocess.run([*sweep, "--out", str(whole)], check=True, timeout=600)
    return sweep, whole / store.RESULTS


def _pool_workers(pid: int) -> list[int]:
    """The spawned pool workers among the children of process ``pid`` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            ppid = int(stat.read_text().rsplit(")", 1)[1].split()[1])
            cmdline = (stat.parent / "cmdline").read_bytes()
        except (OSError, IndexError, ValueError):
            continue
        if ppid == pid and b"spawn_main" in cmdline:
            found.append(int(stat.parent.name))
    return found


def _sigint_pending(pid: int) -> bool:
    """SIGINT sent to process ``pid`` and not delivered yet (/proc/PID/status, ShdPnd)."""
    status = Path(f"/proc/{pid}/status").read_text()
    pending = next(line.split()[1] for line in status.splitlines() if line.startswith("ShdPnd"))
    return bool(int(pending, 16) & (1 << (signal.SIGINT - 1)))


def _wait_until(ready, what: str, proc: subprocess.Popen) -> None:
    deadline = time.monotonic() + 300
    while not ready():
        assert proc.poll() is None, f"the sweep ended before {what}"
        assert time.monotonic() < deadline, f"no {what} after 300 s"
        time.sleep(0.02)


@pytest.mark.parametrize(
    ("uninterrupted", "moment"),
    [
        ("batch", "after the first chunk"),
        ("batch", "while the workers start"),
        ("scalar loop", "after the first chunk"),
    ],
    indirect=["uninterrupted"],
)
def test_interrupted_then_resumed_equals_uninterrupted(uninterrupted, tmp_path, moment):
    """Ctrl-C as a terminal sends it: SIGINT to the whole process group of a running
    ``servo-sim sweep`` (the study loop and its pool workers), once a chunk is kept or as soon
    as the pool exists (its workers still importing); the kept chunks stay and --resume
    computes only the others, into the bytes of an uninterrupted run; for batch and for
    scalar-loop sets alike."""
    sweep, expected = uninterrupted
    cut = tmp_path / "cut"
    proc = subprocess.Popen(
        [*sweep, "--out", str(cut)], stderr=subprocess.PIPE, text=True, start_new_session=True
    )
    if moment == "after the first chunk":
        chunks = cut / store.CHUNKS
        _wait_until(lambda: list(chunks.glob("chunk-*.parquet")), "a kept chunk", proc)
    else:
        # study.json is written once the pool exists; its workers take seconds to import
        # their modules, so a signal now reaches them while they start.
        _wait_until(lambda: (cut / store.STUDY_JSON).is_file(), "study.json", proc)
        _wait_until(lambda: _pool_workers(proc.pid), "pool worker processes", proc)
    # The workers are paused while the signal lands, so on a loaded machine the study cannot
    # finish in between (they ignore SIGINT and resume the chunks they hold).
    workers = _pool_workers(proc.pid)
    for pid in workers:
        os.kill(pid, signal.SIGSTOP)
    try:
        os.killpg(proc.pid, signal.SIGINT)
        _wait_until(lambda: not _sigint_pending(proc.pid), "the study loop taking SIGINT", proc)
    finally:
        for pid in workers:
            os.kill(pid, signal.SIGCONT)
    _, err = proc.communicate(timeout=300)
    assert "Traceback" not in err, f"the interrupt broke the sweep (exit {proc.returncode}): {err}"
    assert proc.returncode == 130, f"exit {proc.returncode}, not 130 (finished first?): {err}"
    assert "interrupted" in err, err
    kept = sorted(p.name for p in (cut / store.CHUNKS).glob("chunk-*.parquet"))
    n_chunks = INTERRUPTED_SETS // INTERRUPTED_CHUNK
    assert len(kept) < n_chunks and not (cut / store.RESULTS).exists()
    if moment == "after the first chunk":
        assert kept and "--resume continues" in err
        assert store.read_record(cut)["status"] == "interrupted"
    subprocess.run([*sweep[:4], str(cut), "--resume", "--no-progress"], check=True, timeout=600)
    record = store.read_record(cut)
    assert record["status"] == "complete"
    assert record["runs"][-1]["computed_chunks"] == n_chunks - len(kept), "kept chunks recomputed"
    assert (cut / store.RESULTS).read_bytes() == expected.read_bytes()
    if sweep is SCALAR_SWEEP:
        assert record["engines"] == {"batch": 2, "scalar": INTERRUPTED_SETS - 2}


def test_ctrl_c_in_the_study_loop_is_a_flag_never_an_exception():
    """A KeyboardInterrupt raised inside concurrent.futures.wait() can leave a future's lock
    held and the pool's result thread blocked on it (a sweep waited for ever after Ctrl-C in a
    loaded suite run): the study loop takes SIGINT as a flag; SIGINT ignored stays ignored."""
    with runner._ctrl_c_presses() as presses:
        os.kill(os.getpid(), signal.SIGINT)
        deadline = time.monotonic() + 10.0
        while not presses and time.monotonic() < deadline:
            time.sleep(0.01)  # the handler runs in the main thread at its next instruction
    assert len(presses) == 1
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with runner._ctrl_c_presses() as presses:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.1)
        assert presses == [] and signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (
            ["--monte-carlo", "plant.model.nope=uniform(0,1)", "--samples", "3"],
            "plant.model.nope: unknown model value",
        ),
        (["--grid", "controllers.0.gains.k_s=10:50:0"], "empty range"),
        (["--grid", "controllers.0.gains.k_s=10:10:3"], "empty range"),
        (
            ["--monte-carlo", "controllers.0.gains.k=beta(1,2)", "--samples", "3"],
            "unknown distribution 'beta'",
        ),
        (["--monte-carlo", "controllers.0.gains.k=uniform(2,1)", "--samples", "3"], "A < B"),
        (["--monte-carlo", "controllers.0.gains.k=normal(1,-1)", "--samples", "3"], "SIGMA > 0"),
        (["--grid", "plant.period=0.001:0.002:2"], "the same for every set"),
        (["--grid", "controllers.1.gains.k=1:2:2"], "studies run one controller"),
        (["--grid", "controllers.0.gains.k=1:2:2", "--criterion", "iae<0.1"], "--criterion"),
        (
            ["--grid", "controllers.0.gains.k=1:2:2", "--scheduler", "tcp://127.0.0.1:{port}"],
            "unreachable",
        ),
    ],
)
def test_bad_specs_give_one_line_and_exit_2(tmp_path, capsys, monkeypatch, options, message):
    monkeypatch.setattr(executors, "CONNECT_TIMEOUT", 1.0)
    options = [o.replace("{port}", str(_closed_port())) for o in options]
    out = tmp_path / "study"
    code = cli.main(["sweep", str(ARSMC), "--duration", "0.01", "--out", str(out), *options])
    err = capsys.readouterr().err
    assert code == 2
    assert err.startswith("servo-sim sweep: ") and err.count("\n") == 1, err
    assert message in err
    assert not out.exists()


def test_study_plot_of_monte_carlo_and_grid(reference, tmp_path, capsys):
    study = reference.parent
    assert cli.main(["study-plot", str(study), "--out", str(tmp_path / "mc"), "--worst", "3"]) == 0
    names = sorted(p.name for p in (tmp_path / "mc").iterdir())
    assert names == [
        "hist_iae.png",
        "scatter_iae_controllers.0.gains.k_s.png",
        "scatter_iae_plant.model.load_inertia.png",
        "worst_cases.csv",
    ]
    rows = list(csv.DictReader((tmp_path / "mc" / "worst_cases.csv").open()))
    iae = pq.read_table(reference).column("iae").to_numpy()
    assert [float(r["iae"]) for r in rows] == sorted(iae, reverse=True)[:3]
    assert rows[0]["replay"] == f"servo-sim sweep {study} --replay-set {int(np.argmax(iae))}"
    grid = tmp_path / "grid"
    code = cli.main(
        [
            "sweep",
            str(ARSMC),
            "--duration",
            "0.05",
            "--out",
            str(grid),
            "--workers",
            "1",
            "--grid",
            "controllers.0.gains.k_s=30:70:3",
            "--grid",
            "controllers.0.gains.k=5,15",
            "--criterion",
            "iae<=0.0088465",
            "--no-progress",
        ]
    )
    assert code == 0
    table = pq.read_table(grid / store.RESULTS)
    assert table.column("controllers.0.gains.k_s").to_pylist() == [
        30.0,
        30.0,
        50.0,
        50.0,
        70.0,
        70.0,
    ]
    assert table.column("controllers.0.gains.k").to_pylist() == [5.0, 15.0] * 3
    capsys.readouterr()
    assert cli.main(["study-plot", str(grid), "--metric", "chattering"]) == 0
    assert (grid / "plots" / "map_chattering.png").stat().st_size > 0
    assert "map_chattering.png" in capsys.readouterr().out


def test_a_grid_with_invalid_sets_reports_them_in_its_line_and_study_json(tmp_path, capsys):
    """k = -1 and -2 are invalid ARSMC gains: the study runs the valid set and says which sets
    errored and why (it used to say only "1 passed the criteria")."""
    out = tmp_path / "study"
    argv = ["sweep", str(ARSMC), "--duration", "0.05", "--out", str(out), "--workers", "1"]
    argv += ["--grid", "controllers.0.gains.k=-1,5,-2", "--criterion", "iae<=1", "--no-progress"]
    assert cli.main(argv) == 0
    line = capsys.readouterr().out
    assert line.startswith(
        f"wrote {out / store.RESULTS}: 3 sets: 1 passed the criteria, 0 failed them, 2 errored "
        "(set 0: ArsmcGains.k = -1.0: must be >= 0; set 2: ArsmcGains.k = -2.0: must be >= 0) ("
    ), line
    assert line.count("\n") == 1
    record = store.read_record(out)
    assert (record["passed"], record["errored"]) == (1, 2)
    assert record["errors"] == [
        {"set_id": 0, "error": "ArsmcGains.k = -1.0: must be >= 0"},
        {"set_id": 2, "error": "ArsmcGains.k = -2.0: must be >= 0"},
    ]
    table = pq.read_table(out / store.RESULTS)
    assert table.column("error").to_pylist() == [
        "ArsmcGains.k = -1.0: must be >= 0",
        None,
        "ArsmcGains.k = -2.0: must be >= 0",
    ]


def test_verdicts_line_lists_at_most_three_errors():
    from servo_sim.study.cli import verdicts

    errors = tuple((i, f"bad {i}") for i in range(5))
    result = runner.StudyResult(Path("s"), 9, 1, 1, 1.0, False, 3, 5, errors)
    assert verdicts(result) == (
        "3 passed the criteria, 1 failed them, 5 errored "
        "(set 0: bad 0; set 1: bad 1; set 2: bad 2; 2 more in study.json)"
    )
    clean = runner.StudyResult(Path("s"), 4, 1, 1, 1.0, False, 4, 0, ())
    assert verdicts(clean) == "4 passed the criteria, 0 failed them, 0 errored"


def test_study_outputs_never_overwrite_inputs(reference, tmp_path, capsys):
    study = reference.parent
    out = tmp_path / "figures"
    assert cli.main(["study-plot", str(study), "--out", str(out)]) == 0
    capsys.readouterr()
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert cli.main(["study-plot", str(study), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"servo-sim study-plot: --out {out}: hist_iae.png (and ")
    assert err.count("\n") == 1 and "--overwrite" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    assert cli.main(["study-plot", str(study), "--out", str(out), "--overwrite"]) == 0
    capsys.readouterr()

    # A study's own files and a run's are never written, even with --overwrite.
    run = tmp_path / "run"
    (run / "params").mkdir(parents=True)
    (run / "run.json").write_text("{}\n")
    recorded = store.read_record(study)
    results = (study / store.RESULTS).read_bytes()
    for argv in (
        ["study-plot", str(study), "--out", str(study / store.STUDY_JSON), "--overwrite"],
        ["study-plot", str(study), "--out", str(run / "params"), "--overwrite"],
        ["sweep", str(ARSMC), "--grid", "controllers.0.gains.k=1,2", "--out", str(run / "bag")],
        ["sweep", str(study), "--replay-set", "1", "--out", str(run / "params" / "set-1")],
    ):
        assert cli.main([*argv, "--overwrite"] if argv[0] == "sweep" else argv) == 2, argv
        err = capsys.readouterr().err
        assert "never written, even with --overwrite" in err and err.count("\n") == 1, err
    assert sorted(p.name for p in run.rglob("*")) == ["params", "run.json"]
    assert store.read_record(study) == recorded
    assert (study / store.RESULTS).read_bytes() == results
