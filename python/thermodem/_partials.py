"""Partial files of a sweep (`.point-*.partial*`: a log or result being written, renamed into
place when complete) and how a rerun knows which ones a killed sweep left behind.

Every writer of a partial holds an exclusive `flock` on it until the file is renamed or removed:
the engine's MCAP logger locks the log it writes, and this module locks the others (npz logs,
the MCAP copy that adds the `sweep` record, result files). The operating system drops a lock
when its process dies, however it dies (SIGKILL included), so a partial that can be locked is
stale: no live process is writing it. A rerun removes those, and leaves the locked ones (another
sweep still writing into the same folder). One gap: `Run.save` writes an npz log by a rename
onto the partial's name (`..point-*.tmp` before it), and the new file is unlocked for the
milliseconds until the `sweep` entry is added and it is renamed into place."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path
from typing import IO, Iterator, List

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows: no flock; partials are then never removed
    fcntl = None  # type: ignore[assignment]

#: What a sweep's partial files are called (`sweep._partial`, `sweep._write_json`, and the
#: temporary file of `Run.save` writing an npz partial).
PATTERNS = (".point-*.partial*", "..point-*.partial*.tmp")


def lock(f: IO[bytes]) -> None:
    """Takes the exclusive lock of the partial open as `f` (held until `f` is closed)."""
    if fcntl is not None:
        fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)


@contextlib.contextmanager
def held(path: Path) -> Iterator[None]:
    """Creates `path` and holds its lock while the block writes it (through other handles)."""
    with open(path, "ab") as f:
        lock(f)
        yield


def remove_stale(folder: Path) -> List[Path]:
    """Removes the partials in `folder` that no process holds a lock on; returns them."""
    removed: List[Path] = []
    if fcntl is None:  # pragma: no cover
        return removed
    for p in sorted(q for pattern in PATTERNS for q in folder.glob(pattern)):
        try:
            with open(p, "rb") as f:
                fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
                os.unlink(p)
            removed.append(p)
        except OSError:  # locked (BlockingIOError), or gone already
            continue
    return removed
