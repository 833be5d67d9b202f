"""``servo-sim sweep DIR --replay-set ID``: one set of a study re-run alone, with its bag.

The set's values are read back from ``results.parquet`` (or redrawn from study.json when the
study is unfinished) and the same per-set experiment the batch ran is run in-process, so its
``servo-sim metrics`` equal the set's row up to the batch's round-off.
"""

from __future__ import annotations

from pathlib import Path

from servo_sim.results.outputs import check_output_dir
from servo_sim.study import store
from servo_sim.study.chunks import base_experiment
from servo_sim.study.sets import set_experiment
from servo_sim.study.spec import StudyError, draw_values, spec_from_dict


def set_values(study: Path, set_id: int) -> tuple[dict, dict[str, float]]:
    """(study.json, the set's parameter values)."""
    record = store.read_record(study)
    n = int(record["n_sets"])
    if not 0 <= set_id < n:
        raise StudyError(f"--replay-set {set_id}: the study has sets 0 .. {n - 1}")
    base = base_experiment(record["experiment"], tuple(sorted(record["overrides"].items())))
    spec = spec_from_dict(base, record["spec"])
    if (study / store.RESULTS).is_file():
        row = store.read_results(study).slice(set_id, 1).to_pylist()[0]
        return record, {k: float(row[k]) for k in spec.keys}
    return record, {k: float(v[set_id]) for k, v in draw_values(spec).items()}


def replay_set(study: Path, set_id: int, out: Path | None, overwrite: bool = False) -> str:
    """Run set ``set_id`` into ``out`` (default ``STUDY/replays/set-ID``); a one-line summary."""
    from servo_sim.analysis.loaded_run import load_run, run_metrics, write_summary
    from servo_sim.sim.in_process import run_in_process

    record, values = set_values(study, set_id)
    base = base_experiment(record["experiment"], tuple(sorted(record["overrides"].items())))
    spec = spec_from_dict(base, record["spec"])
    exp = set_experiment(base, spec.parameters, values)
    target = out or study / "replays" / f"set-{set_id}"
    check_output_dir(target, (), overwrite=True, option="--out")  # never into a run or a bag
    result = run_in_process(exp, target, overwrite, progress=False)
    run = load_run(result.out)
    write_summary(run, run_metrics(run))
    shown = ", ".join(f"{k} = {v:.6g}" for k, v in values.items())
    return f"set {set_id} ({shown}): run {result.out}, bag {result.bag}"
