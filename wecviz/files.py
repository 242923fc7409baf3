"""Atomic file writes: every file the project writes goes through :func:`atomic_path`.

A writer gets a unique temporary path in the target's folder (``tempfile.mkstemp``), writes
it completely, and the file is then flushed to disk (fsync), given the permissions a plain
``open(path, "w")`` would give (0666 minus the umask) and moved onto the target with
``os.replace``. A reader therefore sees the old file or the new one, never half of one; a
failed write removes its temporary file. The temporary name carries the writer's process id
(``.<name>.<pid>.<random>.tmp``): a writer killed outright (SIGKILL) leaves one behind, and
the next write to the same target removes every such orphan whose process no longer exists.

This module imports nothing from wecviz, so every layer may use it.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

__all__ = ["atomic_path", "save_figure", "write_bytes_atomic", "write_json_atomic", "write_text_atomic"]


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def _remove_orphans(target: Path) -> None:
    """Delete temporary files of earlier writers of ``target`` that died before finishing."""
    for tmp in target.parent.glob(f".{target.name}.*.tmp"):
        pid_text = tmp.name[len(target.name) + 2 :].split(".", 1)[0]
        if pid_text.isdigit() and int(pid_text) != os.getpid() and not _pid_alive(int(pid_text)):
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, *, mkdir: bool = True) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on a clean exit it replaces ``path`` atomically.

    The body writes the whole file to the yielded path (by name: NetCDF, PNG, torch writers
    work). Creates the parent folder when ``mkdir``. On an exception the temporary file is
    removed and the target is left as it was.
    """
    target = Path(path)
    if mkdir:
        target.parent.mkdir(parents=True, exist_ok=True)
    _remove_orphans(target)
    fd, name = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def write_json_atomic(path: str | os.PathLike, data: Any, indent: int | None = 1) -> Path:
    """Write standard JSON (no NaN) to ``path`` atomically; returns the path."""
    return write_text_atomic(path, json.dumps(data, indent=indent, allow_nan=False))


def save_figure(fig: Any, path: str | os.PathLike, **savefig_kwargs: Any) -> Path:
    """``fig.savefig`` (matplotlib) atomically; the format comes from the suffix of ``path``."""
    target = Path(path)
    with atomic_path(target) as tmp:
        fig.savefig(tmp, format=target.suffix.lstrip(".") or "png", **savefig_kwargs)
    return target
