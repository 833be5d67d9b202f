"""servo-sim's processes run one BLAS thread (its matrices are tiny, its parallelism is processes);
a value the user set is kept."""

from __future__ import annotations

import subprocess
import sys

import pytest

from servo_sim import blas_threads


@pytest.fixture
def unset(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(blas_threads.VARIABLE, raising=False)


def test_pin_keeps_the_users_value() -> None:
    assert blas_threads.pin({})[blas_threads.VARIABLE] == "1"
    assert blas_threads.pin({blas_threads.VARIABLE: "4"})[blas_threads.VARIABLE] == "4"


@pytest.mark.usefixtures("unset")
def test_the_command_pins_it_before_numpy_loads() -> None:
    """``servo-sim`` sets it in its own process before numpy is imported (OpenBLAS reads it when
    it loads), so its in-process runs and every node it starts get one thread."""
    check = (
        "import sys\n"
        "from servo_sim import cli\n"
        "seen = {}\n"
        "def parser(*_):\n"
        "    import os\n"
        "    seen['numpy'] = 'numpy' in sys.modules\n"
        "    seen['env'] = os.environ.get('OPENBLAS_NUM_THREADS')\n"
        "    raise SystemExit(0)\n"
        "cli.build_parser = parser\n"
        "try:\n"
        "    cli.main([])\n"
        "except SystemExit:\n"
        "    pass\n"
        "print(seen['numpy'], seen['env'])\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", check], capture_output=True, text=True, timeout=60, check=True
    ).stdout
    assert out.split() == ["False", "1"]
