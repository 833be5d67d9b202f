"""A study directory: ``study.json`` (what ran), ``chunks/`` while running, ``results.parquet``.

Each finished chunk is written at once (to a temporary file renamed into place), so an
interrupted study keeps every completed chunk and ``--resume`` runs only the missing ones. When
all chunks exist they are joined in set order into ``results.parquet`` with fixed writer
options, so the file's bytes depend on the sets' values only, not on the chunking or workers.
"""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from servo_sim.results import outputs
from servo_sim.results.rundir import write_json_atomic
from servo_sim.study.spec import StudyError

STUDY_JSON = outputs.STUDY_JSON
RESULTS = outputs.STUDY_RESULTS
CHUNKS = outputs.STUDY_CHUNKS
#: Rows per Parquet row group of results.parquet (fixed: the bytes must not depend on chunks).
ROW_GROUP = 65536


def chunk_path(out: Path, index: int) -> Path:
    """Where chunk ``index`` is kept until the study completes."""
    return out / CHUNKS / f"chunk-{index:06d}.parquet"


def prepare(out: Path, resume: bool, overwrite: bool) -> dict[str, Any] | None:
    """Check the directory; return the recorded study.json when resuming."""
    record = out / STUDY_JSON
    if resume:
        if not record.is_file():
            raise StudyError(f"{out}: no {STUDY_JSON} to resume (start the study without --resume)")
        try:
            return json.loads(record.read_text())
        except json.JSONDecodeError as err:
            raise StudyError(f"{record}: not valid JSON ({err.msg} at line {err.lineno})") from err
    if out.exists() and not out.is_dir():
        raise StudyError(f"{out}: exists and is not a directory")
    if out.exists() and any(out.iterdir()):
        if not overwrite:
            raise StudyError(
                f"{out}: exists and is not empty (--resume continues a study, "
                "--overwrite replaces it)"
            )
        if not (record.is_file() or (out / RESULTS).is_file()):
            raise StudyError(f"{out}: not a study directory; refusing to replace it")
        shutil.rmtree(out)
    (out / CHUNKS).mkdir(parents=True, exist_ok=True)
    return None


def write_record(out: Path, record: dict[str, Any]) -> None:
    """Write study.json atomically."""
    write_json_atomic(out / STUDY_JSON, record)


def write_chunk(out: Path, index: int, table: pa.Table) -> None:
    """Keep a finished chunk (atomic: a half-written chunk never counts as done)."""
    path = chunk_path(out, index)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(f".tmp{os.getpid()}")
    pq.write_table(table.replace_schema_metadata(None), tmp)
    os.replace(tmp, path)


def done_chunks(out: Path, n_chunks: int, schema: pa.Schema) -> set[int]:
    """Indices of the chunks already kept (with the study's schema)."""
    done = set()
    for index in range(n_chunks):
        path = chunk_path(out, index)
        if path.is_file():
            try:
                if pq.read_schema(path).remove_metadata().equals(schema):
                    done.add(index)
            except (OSError, pa.ArrowInvalid):
                continue  # a damaged chunk is recomputed
    return done


def merge(out: Path, n_chunks: int, schema: pa.Schema) -> Path:
    """Join the chunks in set order into results.parquet and drop them."""
    tables = [pq.read_table(chunk_path(out, i), schema=schema) for i in range(n_chunks)]
    table = pa.concat_tables(tables).replace_schema_metadata(None)
    target = out / RESULTS
    tmp = target.with_suffix(f".tmp{os.getpid()}")
    pq.write_table(table, tmp, row_group_size=ROW_GROUP, compression="zstd")
    os.replace(tmp, target)
    shutil.rmtree(out / CHUNKS, ignore_errors=True)
    return target


def read_results(out: Path) -> pa.Table:
    """The study's results table; raises StudyError when there is none yet."""
    path = out / RESULTS
    if not path.is_file():
        raise StudyError(f"{out}: no {RESULTS} (study not finished: servo-sim sweep ... --resume)")
    return pq.read_table(path)


def read_record(out: Path) -> dict[str, Any]:
    """study.json of a study directory."""
    record = out / STUDY_JSON
    if not record.is_file():
        raise StudyError(f"{out}: not a study directory (no {STUDY_JSON})")
    try:
        return json.loads(record.read_text())
    except json.JSONDecodeError as err:
        raise StudyError(f"{record}: not valid JSON ({err.msg} at line {err.lineno})") from err
