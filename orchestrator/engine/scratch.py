"""Temporary folders that a process keeps for its whole life, all removed before it ends.

The command line ends with ``os._exit`` (:func:`auv_cosim.cli.entry`), which skips
``atexit`` and the finalizers of :class:`tempfile.TemporaryDirectory`; so every folder
kept past the call that made it (the extracted FMUs, the compiled kernels of a build, a
compiled step that cannot go to the user's cache) is made here, and :func:`cleanup`
removes them: the command line calls it last, and the extraction's own cleanup
(:func:`auv_cosim.engine.master.cleanup_extracted`) removes its group.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

_FOLDERS: dict[str, list[tempfile.TemporaryDirectory]] = {}


def folder(prefix: str, group: str = "") -> Path:
    """A new temporary folder (in ``$TMPDIR``) named ``prefix...``, kept until :func:`cleanup`."""
    tmp = tempfile.TemporaryDirectory(prefix=prefix)
    _FOLDERS.setdefault(group, []).append(tmp)
    return Path(tmp.name)


def cleanup(group: str | None = None) -> None:
    """Remove the folders of ``group`` (None: every group)."""
    for name in list(_FOLDERS) if group is None else [group]:
        for tmp in _FOLDERS.pop(name, []):
            tmp.cleanup()


__all__ = ["folder", "cleanup"]
