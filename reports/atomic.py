"""Atomic file replacement for the report files (``report.html``, ``report.pdf``,
``report.json``): written to a temporary file in the same folder, fsync'd, then renamed over
the target, so a full disk or a crash leaves the previous file (or none), never a partial
one. (``mcloads.campaign.store`` has its own copy: ``reports`` imports nothing of ours.)"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def replace_atomically(path, write):
    """``write(tmp_path)`` then fsync and ``os.replace(tmp_path, path)``; returns what
    ``write`` returns. On any error the temporary file is removed and ``path`` is as it was."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        os.chmod(tmp, 0o644)
        out = write(Path(tmp))
        with open(tmp, "rb+") as fh:  # on disk before the rename (a crash: old or new)
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise
    return out


def write_atomic(path, data: bytes) -> None:
    """Write the bytes ``data`` to ``path`` atomically (:func:`replace_atomically`)."""
    replace_atomically(path, lambda tmp: tmp.write_bytes(data))
