"""Outputs never overwrite inputs: ``export`` and ``plot`` refuse a run's own files (run.json,
bag/, summary.json, params/, logs/) even with --overwrite and any other existing file without
it; numeric options are checked while the command line is parsed. Each refusal is one line and
exit 2, and the run's files are byte for byte as before.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import pytest

from servo_sim import cli
from servo_sim.experiment import load_experiment
from servo_sim.paths import config_dir
from servo_sim.results.outputs import check_output_dir, check_output_file, protected
from servo_sim.results.rundir import OutputError
from servo_sim.sim.in_process import run_in_process

SERVO_SIM = str(Path(sys.executable).parent / "servo-sim")


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    """A recorded run (in-process, 0.3 s open loop) with a ROS run's params/ and logs/ too."""
    run = tmp_path_factory.mktemp("outputs") / "run"
    result = run_in_process(
        load_experiment(config_dir() / "experiments" / "open_loop_step.yaml"), run, progress=False
    )
    assert cli.main(["metrics", str(run)]) == 0
    (run / "summary.json").write_text('{"run": "open_loop_step"}\n')
    (run / "params").mkdir()
    (run / "params" / "motor_sim.yaml").write_text("motor_sim: {ros__parameters: {}}\n")
    (run / "logs").mkdir()
    (run / "logs" / "motor_sim.stdout").write_text("")
    assert result.bag == run / "bag"
    return run


def tree(path: Path) -> dict[str, str]:
    """Every file under ``path`` -> the SHA-256 of its bytes."""
    return {
        str(p.relative_to(path)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(path.rglob("*"))
        if p.is_file()
    }


def one_line_exit_2(capsys, argv: list[str]) -> str:
    """Run ``servo-sim ARGV`` in this process; its stderr, asserted to be one line and exit 2."""
    try:
        code = cli.main(argv)
    except SystemExit as exit_:  # argparse's parse errors
        code = exit_.code
    out, err = capsys.readouterr()
    assert (code, out) == (2, ""), (code, out, err)
    assert err.count("\n") == 1 and "Traceback" not in err, err
    return err


def test_export_onto_run_json_is_refused_and_run_json_unchanged(run_dir: Path) -> None:
    """The issue's command through the real CLI, with and without --overwrite."""
    before = tree(run_dir)
    for extra in ([], ["--overwrite"]):
        done = subprocess.run(
            [SERVO_SIM, "export", str(run_dir / "bag"), "--csv", str(run_dir / "run.json"), *extra],
            capture_output=True,
            text=True,
            timeout=120,
            check=False,
        )
        assert done.returncode == 2, done
        assert done.stdout == ""
        assert done.stderr == (
            f"servo-sim export: --csv {run_dir / 'run.json'}: run.json belongs to the run "
            f"{run_dir.resolve()}; it is never written, even with --overwrite\n"
        )
    assert tree(run_dir) == before
    # plot and metrics still read the run
    assert cli.main(["metrics", str(run_dir)]) == 0


@pytest.mark.parametrize(
    "target",
    [
        "run.json",
        "summary.json",
        "bag",
        "bag/run.csv",
        "bag/bag.mcap",
        "bag/metadata.yaml",
        "params/motor_sim.yaml",
        "params/new.csv",
        "logs/run.csv",
    ],
)
@pytest.mark.parametrize("overwrite", [False, True])
def test_a_runs_own_files_are_never_export_targets(
    run_dir: Path, capsys, target: str, overwrite: bool
) -> None:
    before = tree(run_dir)
    path = run_dir / target
    err = one_line_exit_2(
        capsys,
        ["export", str(run_dir / "bag"), "--csv", str(path)]
        + (["--overwrite"] if overwrite else []),
    )
    assert err.startswith(f"servo-sim export: --csv {path}: "), err
    assert "never written, even with --overwrite" in err
    assert tree(run_dir) == before
    assert not (run_dir / "params" / "new.csv").exists()


def test_an_existing_csv_is_replaced_only_with_overwrite(run_dir: Path, tmp_path, capsys) -> None:
    csv = tmp_path / "run.csv"
    csv.write_text("mine\n")
    err = one_line_exit_2(capsys, ["export", str(run_dir / "bag"), "--csv", str(csv)])
    assert err == f"servo-sim export: --csv {csv}: already exists; pass --overwrite to replace it\n"
    assert csv.read_text() == "mine\n"
    argv = ["export", str(run_dir / "bag"), "--csv", str(csv), "--overwrite"]
    assert cli.main(argv) == 0
    assert csv.read_text().startswith("t,theta,omega")
    # A new file beside the run's own ones is fine.
    assert cli.main(["export", str(run_dir / "bag"), "--csv", str(tmp_path / "new.csv")]) == 0
    capsys.readouterr()
    err = one_line_exit_2(
        capsys, ["export", str(run_dir / "bag"), "--csv", str(tmp_path / "no" / "x.csv")]
    )
    assert "no directory" in err


@pytest.mark.parametrize("target", ["bag", "bag/plots", "params", "params/plots", "run.json"])
def test_plots_never_go_into_a_runs_own_files(run_dir: Path, capsys, target: str) -> None:
    before = tree(run_dir)
    for extra in ([], ["--overwrite"]):
        out = run_dir / target
        err = one_line_exit_2(capsys, ["plot", str(run_dir), "--out", str(out), *extra])
        assert err.startswith(f"servo-sim plot: --out {out}: "), err
    assert tree(run_dir) == before
    assert not (run_dir / "bag" / "plots").exists() and not (run_dir / "params" / "plots").exists()


def test_existing_plots_are_replaced_only_with_overwrite(run_dir: Path, tmp_path, capsys) -> None:
    out = tmp_path / "plots"
    assert cli.main(["plot", str(run_dir), "--out", str(out)]) == 0
    capsys.readouterr()
    written = tree(out)
    assert "time_response.png" in written
    (out / "time_response.png").write_bytes(b"mine")
    err = one_line_exit_2(capsys, ["plot", str(run_dir), "--out", str(out)])
    assert err.startswith(f"servo-sim plot: --out {out}: ") and "--overwrite" in err, err
    assert (out / "time_response.png").read_bytes() == b"mine"
    assert cli.main(["plot", str(run_dir), "--out", str(out), "--overwrite"]) == 0
    assert (out / "time_response.png").read_bytes().startswith(b"\x89PNG")
    # Into the run directory itself: its own files are untouched.
    before = tree(run_dir)
    assert cli.main(["plot", str(run_dir), "--out", str(run_dir)]) == 0
    after = tree(run_dir)
    assert {k: v for k, v in after.items() if k in before} == before
    for name in set(after) - set(before):
        (run_dir / name).unlink()


def test_protected_paths(run_dir: Path, tmp_path: Path) -> None:
    assert protected(run_dir) == ""
    assert protected(run_dir / "figure.png") == ""
    assert "belongs to the run" in protected(run_dir / "bag" / ".." / "run.json")
    link = tmp_path / "link.csv"
    link.symlink_to(run_dir / "run.json")
    assert "belongs to the run" in protected(link)
    # A bag anywhere (metadata.yaml beside its storage), and a storage file on its own.
    assert "belongs to the run" in protected(run_dir / "bag")
    loose = tmp_path / "loose_bag"
    loose.mkdir()
    (loose / "metadata.yaml").write_text((run_dir / "bag" / "metadata.yaml").read_text())
    assert protected(loose / "x.csv") == f"{loose} is a bag"
    alone = tmp_path / "alone.mcap"
    alone.write_bytes((run_dir / "bag" / "bag.mcap").read_bytes())
    assert "storage file" in protected(alone)
    with pytest.raises(OutputError, match="never written"):
        check_output_file(alone, True, "--csv")
    with pytest.raises(OutputError, match=r"a\.png already exists"):
        (tmp_path / "a.png").write_text("")
        check_output_dir(tmp_path, ["a.png", "b.png"], False, "--out")
    assert check_output_dir(tmp_path, ["a.png"], True, "--out") == tmp_path


# -- numeric options --------------------------------------------------------------------------

BAD_OPTIONS = [
    (
        ["run", "x.yaml", "--out", "d", "--timeout", "-5"],
        "argument --timeout: expected a number > 0",
    ),
    (["run", "x.yaml", "--out", "d", "--timeout", "inf"], "argument --timeout"),
    (["run", "x.yaml", "--out", "d", "--domain-id", "300"], "argument --domain-id"),
    (["run", "x.yaml", "--out", "d", "--foxglove", "70000"], "expected a port number in 0..65535"),
    (["lab", "--port", "-1"], "argument --port: expected a port number"),
    (["replay", "b", "--rate", "-1"], "argument --rate: expected a number >= 0"),
    (["replay", "b", "--wait-timeout", "0"], "argument --wait-timeout: expected a number > 0"),
    (["replay", "b", "--wait-subscribers", "-2"], "argument --wait-subscribers"),
    (["param", "get", "n", "c", "--timeout", "nan"], "argument --timeout"),
    (["sweep", "x.yaml", "--workers", "0"], "argument --workers: expected an integer >= 1"),
    (["sweep", "x.yaml", "--samples", "-3"], "argument --samples"),
    (["sweep", "x.yaml", "--chunk-size", "0"], "argument --chunk-size"),
    (["sweep", "x.yaml", "--duration", "-1"], "argument --duration"),
    (["sweep", "x.yaml", "--seed", "-1"], "argument --seed: expected an integer >= 0"),
    (["sweep", "x.yaml", "--workers", "two"], "got 'two'"),
    (["study-plot", "s", "--worst", "-1"], "argument --worst"),
]


@pytest.mark.parametrize(("argv", "message"), BAD_OPTIONS, ids=lambda v: " ".join(v)[:40])
def test_numeric_options_are_checked_before_anything_runs(capsys, argv, message) -> None:
    err = one_line_exit_2(capsys, argv)
    assert err.startswith(f"servo-sim {argv[0]}") and message in err, err


@pytest.mark.parametrize(
    "argv",
    [
        ["run", "config/experiments/open_loop_step.yaml", "--out", "never", "--timeout", "-5"],
        ["sweep", "config/experiments/pid_speed_ki_sweep.yaml", "--out", "never", "--workers", "0"],
        ["lab", "--port", "70000"],
    ],
)
def test_numeric_options_through_the_real_cli(tmp_path: Path, argv: list[str]) -> None:
    done = subprocess.run(
        [SERVO_SIM, *argv], capture_output=True, text=True, timeout=120, check=False, cwd=tmp_path
    )
    assert done.returncode == 2, done
    assert done.stdout == "" and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith(f"servo-sim {argv[0]}: argument "), done.stderr
    assert not (tmp_path / "never").exists()
