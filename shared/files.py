"""Writing output files all-or-nothing: every file goes to a temporary name first, then all are renamed."""

from __future__ import annotations

import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

__all__ = ["write_files_atomically"]


def _file_mode() -> int:
    """The mode an ordinary new file gets here: 0666 less the process's umask (0644 under the usual 022)."""
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_files_atomically(out_dir: str | os.PathLike[str], files: Mapping[str, bytes | str], *,
                           prune: Sequence[str] = ()) -> list[Path]:
    """Write ``{file name: content}`` into ``out_dir`` (created if needed) and return the paths.

    Every file is written and flushed to a temporary file in ``out_dir`` before any is renamed into
    place, so a failure while writing (disk full, bad content) leaves no new file at all. Each rename is
    atomic; a crash between two renames can leave some files new and the rest as they were. Once all
    are in place, files matching a ``prune`` glob that this write did not produce are removed (the
    outputs of an earlier write that this one no longer describes).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    mode = _file_mode()
    staged: list[tuple[Path, Path]] = []
    try:
        for name, content in files.items():
            if Path(name).name != name:
                raise ValueError(f"output file name {name!r} must not contain a directory")
            data = content.encode("utf-8") if isinstance(content, str) else content
            fd, tmp = tempfile.mkstemp(prefix=f".{name}.", suffix=".tmp", dir=out)
            with os.fdopen(fd, "wb") as handle:
                os.fchmod(handle.fileno(), mode)  # mkstemp's 0600 is for secrets; these are outputs to share
                handle.write(data)
                handle.flush()
                os.fsync(handle.fileno())
            staged.append((Path(tmp), out / name))
    except BaseException:
        for temporary, _ in staged:
            temporary.unlink(missing_ok=True)
        raise
    for temporary, final in staged:
        os.replace(temporary, final)
    written = {final.name for _, final in staged}
    for pattern in prune:
        for stale in out.glob(pattern):
            if stale.name not in written and stale.is_file():
                stale.unlink()
    return [final for _, final in staged]
