"""Where a command may write its outputs: never over a run's or a study's own files or into a
bag, even with ``--overwrite``; over any other existing file only with ``--overwrite``.

``export``, ``plot``, ``sweep`` and ``study-plot`` check every file they will write before they
read or write anything, so a refused command leaves every file as it was.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

from servo_sim.results.rundir import RUN_JSON, OutputError

SUMMARY_JSON = "summary.json"
#: A run directory's own entries (``servo-sim run``): its record, bag, metrics, node
#: parameters and logs.
RUN_FILES = (RUN_JSON, "bag", SUMMARY_JSON, "params", "logs")
STUDY_JSON = "study.json"
STUDY_RESULTS = "results.parquet"
STUDY_CHUNKS = "chunks"
#: A study directory's own entries (``servo-sim sweep``).
STUDY_FILES = (STUDY_JSON, STUDY_RESULTS, STUDY_CHUNKS)
#: Storage files of a rosbag2 bag (the bag directory also holds ``metadata.yaml``).
BAG_SUFFIXES = (".mcap", ".db3")


def _is_run(directory: Path) -> bool:
    return (directory / RUN_JSON).is_file() or (directory / "bag").is_dir()


def _is_bag(directory: Path) -> bool:
    return (directory / "metadata.yaml").is_file()


def protected(path: str | Path) -> str:
    """Why nothing may be written at ``path`` ("" if it may): it is, or lies inside, a run's
    own file, a study's own file, a bag directory or a bag's storage file."""
    target = Path(path).resolve()  # symlinks and ``..`` of the parts that exist
    if target.suffix in BAG_SUFFIXES and target.is_file():
        return f"{target} is a bag's storage file"
    for part in (target, *target.parents):
        owner = part.parent
        if part.name in RUN_FILES and _is_run(owner):
            return f"{part.name} belongs to the run {owner}"
        if part.name in STUDY_FILES and (owner / STUDY_JSON).is_file():
            return f"{part.name} belongs to the study {owner}"
        if part.is_dir() and _is_bag(part):
            return f"{part} is a bag"
    return ""


def _refuse_protected(option: str, path: Path) -> None:
    reason = protected(path)
    if reason:
        raise OutputError(f"{option} {path}: {reason}; it is never written, even with --overwrite")


def check_output_file(path: str | Path, overwrite: bool, option: str) -> Path:
    """``path`` as a file a command may write (``option`` names it in the error).

    Raises
    ------
    OutputError
        ``path`` is protected (:func:`protected`), a directory, in a directory that does not
        exist, or an existing file while ``overwrite`` is false.
    """
    path = Path(path)
    _refuse_protected(option, path)
    if path.is_dir():
        raise OutputError(f"{option} {path}: is a directory; give a file name")
    if not path.parent.is_dir():
        raise OutputError(f"{option} {path}: no directory {path.parent}")
    if path.exists() and not overwrite:
        raise OutputError(f"{option} {path}: already exists; pass --overwrite to replace it")
    return path


def check_output_dir(
    directory: str | Path, files: Iterable[str], overwrite: bool, option: str
) -> Path:
    """``directory`` as one a command may create and write ``files`` (names) into.

    Raises
    ------
    OutputError
        ``directory`` or one of the files is protected, ``directory`` is not a directory, or
        one of the files exists while ``overwrite`` is false.
    """
    directory = Path(directory)
    _refuse_protected(option, directory)
    if directory.exists() and not directory.is_dir():
        raise OutputError(f"{option} {directory}: exists and is not a directory")
    existing = []
    for name in files:
        _refuse_protected(option, directory / name)
        if (directory / name).exists():
            existing.append(name)
    if existing and not overwrite:
        more = f" (and {len(existing) - 1} more)" if len(existing) > 1 else ""
        raise OutputError(
            f"{option} {directory}: {existing[0]}{more} already exists; pass --overwrite to replace"
        )
    return directory
