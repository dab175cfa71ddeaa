"""Writing output files all-or-nothing: every file goes to a temporary name first, then all are renamed."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

__all__ = ["write_files_atomically"]


def write_files_atomically(out_dir: Path | str, files: Mapping[str, bytes | str]) -> list[Path]:
    """Write ``{file name: content}`` into ``out_dir`` (created if needed) and return the paths.

    Every file is written and flushed to a temporary file in ``out_dir`` before any is renamed into
    place, so a failure while writing (disk full, bad content) leaves no new file at all. Each rename is
    atomic; a crash between two renames can leave some files new and the rest as they were.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    staged: list[tuple[Path, Path]] = []
    try:
        for name, content in files.items():
            if Path(name).name != name:
                raise ValueError(f"output file name {name!r} must not contain a directory")
            data = content.encode("utf-8") if isinstance(content, str) else content
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out)
            with os.fdopen(fd, "wb") as handle:
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
            staged.append((Path(tmp), out / name))
    except BaseException:
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)
        raise
    for tmp, final in staged:
        os.replace(tmp, final)
    return [final for _, final in staged]
