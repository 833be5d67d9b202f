"""The rosbags writer internals the recorder relies on, in one place, for the pinned rosbags only.

rosbags' ``Writer`` has no flush: its MCAP storage keeps the open chunk in memory until it
exceeds 1 MiB and its SQLite storage commits on close. :func:`flush` reaches into the storage
plugin (``storage.chunk``, ``close_chunk()``, ``bio``, ``conn``) so a SIGKILL loses at most one
flush period. ``tests/test_compat.py`` fails when the installed rosbags is not
:data:`PINNED_VERSION`, so an upgrade re-checks this against the new release before it is pinned.
"""

from __future__ import annotations

from rosbags.rosbag2 import Writer
from rosbags.rosbag2.storage_mcap import McapWriter
from rosbags.rosbag2.storage_sqlite3 import Sqlite3Writer

__all__ = ["PINNED_VERSION", "flush"]

#: The rosbags release these internals were checked against (requirements.txt).
PINNED_VERSION = "0.11.9"


def flush(writer: Writer) -> None:
    """Push what ``writer`` recorded so far to the OS: close the open MCAP chunk and flush the
    file, or commit the SQLite transaction."""
    storage = writer.storage
    if isinstance(storage, McapWriter):
        if storage.chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()
    elif isinstance(storage, Sqlite3Writer):
        storage.conn.commit()
