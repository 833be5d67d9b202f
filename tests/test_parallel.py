"""The parallel reproduce: experiments cross to worker processes intact, and the inline executor
behaves as a pool does."""

from __future__ import annotations

import pickle
from pathlib import Path

import pytest

from servo_sim.errors import ServoSimError
from servo_sim.experiment import load_experiments
from servo_sim.tools import parallel

EXPERIMENTS = Path(__file__).resolve().parents[1] / "config" / "experiments"


@pytest.mark.parametrize("path", sorted(EXPERIMENTS.glob("*.yaml")), ids=lambda p: p.stem)
def test_every_experiment_pickles_to_an_equal_one(path: Path) -> None:
    for exp in load_experiments(path):
        back = pickle.loads(pickle.dumps(exp))
        assert back == exp
        assert back.plant_settings.period == exp.plant_settings.period


def test_inline_executor_hands_back_results_and_errors() -> None:
    pool = parallel.InlineExecutor()
    assert pool.submit(divmod, 7, 2).result() == (3, 1)
    with pytest.raises(ZeroDivisionError):
        pool.submit(divmod, 1, 0).result()


def test_workers_from_the_environment(monkeypatch) -> None:
    monkeypatch.setenv(parallel.WORKERS_ENV, "1")
    assert isinstance(parallel.executor(), parallel.InlineExecutor)
    monkeypatch.setenv(parallel.WORKERS_ENV, "two")
    with pytest.raises(ServoSimError, match="SERVO_SIM_WORKERS"):
        parallel.workers()
