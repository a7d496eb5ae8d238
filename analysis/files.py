"""The one way the analysis package writes a text file: whole or not at all."""

from __future__ import annotations

import os
import secrets
import stat
from pathlib import Path


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` whole or not at all: into a temp file in the same
    folder, fsynced, then renamed over ``path`` (``os.replace``), so that neither a reader nor a
    crash ever sees part of it. A path that is not a regular file is refused. An existing file
    keeps its permissions (a new one gets open()'s, 0o666 less the umask) and a symlink stays one
    (its target is replaced); a failure removes the temp file."""
    target = Path(os.path.realpath(path))
    if target.exists() and not target.is_file():  # a device, a fifo, a directory: never replaced
        raise OSError(f"{path} exists and is not a regular file: refused")
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(4)}.tmp")
    fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    try:
        with os.fdopen(fd, "wb") as fh:
            if target.exists():
                os.fchmod(fh.fileno(), stat.S_IMODE(target.stat().st_mode))
            fh.write(text.encode("utf-8"))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return Path(path)
