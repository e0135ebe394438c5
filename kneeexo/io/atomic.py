"""Atomic file output: a result appears under its final name only when it is complete.

Every writer goes to a temporary file in the target's own directory (so ``os.replace`` is a
rename on one filesystem, which POSIX makes atomic), flushes and fsyncs it, renames it onto
the target and then fsyncs the directory so the rename itself survives a power cut.
If the body raises, the temporary file is deleted and an existing target is left untouched.
A process killed with SIGKILL can leave a hidden ``.<name>.<pid>.<random>.tmp`` file behind,
but never a partial file under the target name. The next write of the same target removes
the temporaries of that target whose writer is no longer running (a job's outputs are
written by that job only, so in a folder that several jobs share, such as
results/starts/<scenario>/, no other job's temporary is touched); a job that takes a whole
folder over removes every temporary in it (remove_temporaries).
"""

from __future__ import annotations

import contextlib
import glob
import os
import secrets
from collections.abc import Iterator
from pathlib import Path

__all__ = ["atomic_path", "fsync_directory", "remove_temporaries", "write_bytes_atomic",
           "write_text_atomic"]


def _temp_path_for(target: Path) -> Path:
    # Hidden, same directory, and unique per process and call so that concurrent writers
    # (e.g. parallel Snakemake jobs) never share a temporary file.
    return target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")


def _writer_gone(target: Path, temp: Path) -> bool:
    """Whether temp is a temporary of target (_temp_path_for) whose writing process no
    longer runs on this machine."""
    middle = temp.name[len(target.name) + 2:-len(".tmp")].split(".")
    if len(middle) != 2 or not middle[0].isdigit():
        return False  # not one of ours (another target's name can share the prefix)
    pid = int(middle[0])
    if pid == os.getpid():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # it runs, under another user
        return False
    return False


def _remove_stale_temporaries(target: Path) -> None:
    """Delete the temporaries of target that killed writers left (see the module docstring)."""
    for temp in target.parent.glob(f".{glob.escape(target.name)}.*.tmp"):
        if _writer_gone(target, temp):
            with contextlib.suppress(FileNotFoundError):
                temp.unlink()


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def fsync_directory(directory: str | os.PathLike[str]) -> None:
    """Flush a directory entry to disk; a no-op where directories cannot be opened (Windows)."""
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        # Some filesystems (and all of Windows) refuse fsync on directories; the rename has
        # still happened, only its durability across a power cut is not guaranteed.
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path to write to; on success it is fsynced and renamed onto ``target``.

    For libraries that write by file name (h5py, matplotlib, rerun). The temporary file need
    not exist when the body ends if the body raised; if the body succeeds it must have created
    it. On any exception the temporary file is removed and ``target`` is not modified.
    """
    target = Path(target)
    _remove_stale_temporaries(target)
    tmp = _temp_path_for(target)
    try:
        yield tmp
        if not tmp.exists():
            raise FileNotFoundError(f"{target}: the writer did not create the temporary file {tmp}")
        _fsync_file(tmp)
        os.replace(tmp, target)
    except BaseException:
        # BaseException so that KeyboardInterrupt also cleans up.
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    fsync_directory(target.parent)


def remove_temporaries(folder: str | os.PathLike[str]) -> list[Path]:
    """Delete the temporary files that killed writers left in ``folder`` (not its subfolders)
    and return them. Only for a folder no other process is writing to: a job's own run
    folder, which Snakemake gives to one job at a time."""
    stale = sorted(Path(folder).glob(".*.tmp"))
    for path in stale:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
    return stale


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (complete file or no change)."""
    with atomic_path(path) as tmp, open(tmp, "xb") as fh:
        fh.write(data)


def write_text_atomic(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically; newlines are written as given (no translation)."""
    write_bytes_atomic(path, text.encode(encoding))
