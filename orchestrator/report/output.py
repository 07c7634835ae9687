"""Result folders that never hold a mix of two runs, and that one process writes at a time.

A command first *claims* its output folder (:func:`claim`), before it runs anything: the
folder is created if needed, a file is written and removed in it to see that it is
writable, a lock file (``.auv-cosim.lock``, an exclusive ``flock``) is taken in it so that
a second process writing to the same folder is refused at once, and a folder that holds
the results of another run is refused unless ``force``, or, for a default folder
(``numbered``), left alone: the run goes to the first of ``NAME-2``, ``NAME-3``, ... that is
free or holds the same run. What makes a run the same is its *inputs*: a fingerprint
(:func:`fingerprint`) of everything its results depend on (the scenario, the parameter
values, the FMUs' build, a controller FMU's content, the options that shape the files),
kept in the record as ``"inputs"``.

A rerun of the same inputs replaces the earlier results only with results as complete:
where the folder holds a complete run (not interrupted, no failure) and the new one is not
complete, the commit keeps the earlier run and drops the new one (:attr:`Claim.kept`;
the runs are deterministic, so the partial run is a part of the kept one). ``force``
replaces whatever is there.

The results are then written into a staging folder (:func:`staged`), the record file
(``summary.json``, ``tune.json``, ``sweep.json``, with the size and SHA-256 of every
other file under ``"files"``) last, and committed in one step: on Linux the staging
folder and the result folder are swapped with ``renameat2(RENAME_EXCHANGE)``, one atomic
operation, and the previous results are removed after it. At every moment, also after
a ``kill -9``, the folder therefore holds either the previous complete results or the new
complete ones (a partial run's record says ``"interrupted": true``), never a mix, and
files of an earlier run that the new one does not write (plots of a run that failed at
t = 0) are gone with it.

The swap needs a folder that holds nothing but results of this tool (what the
previous record lists), writable parent folder on the same file system, and no symbolic
link. Otherwise every file is still written under a temporary name and moved to its
final name with ``os.replace``, the record last, and stale files that the previous record
listed are removed after it; files the tool did not write are never touched. A failure
while writing (a full disk) removes the staging folder and leaves the previous results as
they were; it is reported as :class:`WriteError` naming the folder and the reason.

A folder without a JSON record of its own (the folder of a comparison) gets a hidden
list of the files written into it (``.auv-cosim-files.json``) for the same cleaning.
"""
from __future__ import annotations

import csv
import ctypes
import dataclasses
import errno
import hashlib
import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

from auv_cosim.models.errors import AuvCosimError
from auv_cosim.models.files import InputFileError, read_text_file

from ..engine import signals

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: no locking
    fcntl = None

LOCK = ".auv-cosim.lock"
MANIFEST = ".auv-cosim-files.json"
#: The record files of the kinds of results; a folder holds at most one kind.
RECORDS = ("summary.json", "tune.json", "sweep.json", "envelope.json")
#: What a run folder written before records listed their files holds.
_LEGACY = frozenset({"results.csv", "units.json", "summary.json", "errors.png", "path3d.png", "actuators.png"})
_STAGING = ".auv-cosim-staging-"
_PROBE = ".auv-cosim-probe-"
#: Largest record file read back (bytes).
_MAX_RECORD_BYTES = 64 << 20
#: The record's key of the fingerprint of a run's inputs.
INPUTS = "inputs"
#: Numbered folders tried beside a default folder that holds another run (NAME-2 ... NAME-N).
MAX_NUMBERED = 999
_RENAME_EXCHANGE = 2
_AT_FDCWD = -100


class OutputError(AuvCosimError, ValueError):
    """An output folder cannot be used: not a folder, not writable, in use, or it holds the
    results of another run."""


class _Taken(OutputError):
    """The folder holds the results of another run, or another process writes it."""


class WriteError(AuvCosimError, RuntimeError):
    """The results could not be written (a full disk, an I/O error); the folder keeps its
    previous results."""


@dataclass
class Claim:
    """An output folder claimed by this process: its lock and how it can be committed."""

    path: Path
    fds: list[int] = field(default_factory=list)
    sibling_staging: bool = False
    force: bool = False             #: replace whatever the folder holds
    asked: Path | None = None       #: the folder asked for, where it held another run (``path`` is numbered)
    created: Path | None = None     #: the first folder this claim created (removed again if left empty)
    kept: bool = False              #: a commit kept the complete earlier run (the new one was not complete)

    def release(self) -> None:
        for fd in self.fds:
            try:
                os.close(fd)
            except OSError:
                pass
        self.fds.clear()
        _CLAIMS.pop(str(self.path), None)
        if self.created is not None:
            _remove_if_unused(self.path, self.created)


_CLAIMS: dict[str, Claim] = {}


def _key(folder: Path | str) -> Path:
    return Path(os.path.abspath(folder))


def _canonical(value: Any) -> Any:
    """``value`` as JSON-ready data that tells apart every difference a run sees: the fields
    of dataclasses, mappings (keys sorted when written), sequences, and floats by their
    exact repr (``10`` and ``10.0`` differ: an FMU types them apart)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {"type": type(value).__name__,
                **{f.name: _canonical(getattr(value, f.name)) for f in dataclasses.fields(value)}}
    if isinstance(value, Mapping):
        return {str(k): _canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_canonical(v) for v in value]
    if value is None or isinstance(value, (bool, int, str)):
        return value
    if isinstance(value, float):
        return {"float": repr(value)}
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return _canonical(value.tolist())
    raise TypeError(f"no fingerprint of a {type(value).__name__}")


def fingerprint(*parts: Any) -> str:
    """The fingerprint of a run's inputs: the SHA-256 of ``parts`` as canonical JSON."""
    text = json.dumps(_canonical(parts), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def file_digest(path: Path | str) -> str:
    """The SHA-256 of a file's content (a controller FMU, an .ssp: part of a run's inputs)."""
    return _digest(Path(path))["sha256"]


def complete(record: Mapping[str, Any] | None) -> bool:
    """Whether a record is of a complete run: not interrupted (also not its seeds' runs) and
    without a failure."""
    return (record is not None and record.get("interrupted") is not True and not record.get("failure")
            and not record.get("seeds_interrupted_by"))


def _missing_ancestor(path: Path) -> Path | None:
    """The outermost folder of ``path`` that does not exist yet (None: it exists)."""
    first = None
    for folder in (path, *path.parents):
        if os.path.lexists(folder):
            break
        first = folder
    return first


def _remove_if_unused(path: Path, created: Path) -> None:
    """Remove a folder that a claim created and nothing was written to (only the lock in
    it), and its parents up to ``created`` while they are empty."""
    try:
        if set(os.listdir(path)) - {LOCK}:
            return
        (path / LOCK).unlink(missing_ok=True)
        for folder in (path, *path.parents):
            folder.rmdir()
            if folder == created:
                break
    except OSError:
        pass


def _lock(path: Path, folder: Path) -> int:
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    if fcntl is None:  # pragma: no cover
        return fd
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as exc:
        holder = ""
        try:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip()
        except OSError:
            pass
        os.close(fd)
        if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise _Taken(f"{folder} is being written by another auv-cosim process"
                              + (f" (pid {holder})" if holder.isdigit() else "")
                              + "; wait for it or choose another --out") from None
        raise
    os.ftruncate(fd, 0)
    os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
    return fd


def _staging_names(folder: Path) -> tuple[str, str]:
    """Name prefixes of this folder's staging folders: beside it, and inside it."""
    return f".{folder.name}{_STAGING}", _STAGING


def _remove_leftovers(folder: Path) -> None:
    """Staging folders and probes left by killed processes (the lock says none is alive)."""
    beside, inside = _staging_names(folder)
    candidates = [folder / n for n in os.listdir(folder) if n.startswith((inside, _PROBE))]
    try:
        candidates += [folder.parent / n for n in os.listdir(folder.parent) if n.startswith(beside)]
    except OSError:
        pass
    for path in candidates:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            try:
                path.unlink()
            except OSError:
                pass


def _read_record(path: Path) -> dict | None:
    try:
        data = json.loads(read_text_file(path, "record", _MAX_RECORD_BYTES))
    except (InputFileError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def held_record(folder: Path | str, record: str | None = None) -> dict | None:
    """What the folder's results say of themselves: its record (``record``, or whichever of
    :data:`RECORDS` it holds), or for a folder without one its hidden list of files; None
    where there is none."""
    folder = Path(folder)
    for name in ([record] if record else []) + [n for n in RECORDS if n != record]:
        if (folder / name).is_file():
            return _read_record(folder / name) or {}
    return _read_record(folder / MANIFEST) if (folder / MANIFEST).is_file() else None


def _check_identity(folder: Path, record: str | None, identity: Mapping[str, Any]) -> None:
    another = f"{folder} holds the results of another run; choose another --out or add --force"
    for name in RECORDS:
        if (folder / name).exists() and name != record:
            raise _Taken(f"{folder} holds the results of another kind of study ({name}); "
                         "choose another --out or add --force")
    old = held_record(folder, record)
    if old is not None and any(old.get(k) != v for k, v in identity.items()):
        raise _Taken(another)
    if record == "summary.json" and (folder / "results.csv").exists() and old is None:
        raise _Taken(another)


def _numbered(path: Path) -> Iterator[Path]:
    yield path
    for n in range(2, MAX_NUMBERED + 1):
        yield path.with_name(f"{path.name}-{n}")


def claim(folder: Path | str, *, record: str | None = None, identity: Mapping[str, Any] | None = None,
          force: bool = False, numbered: bool = False) -> Claim:
    """Claim an output folder before a run (see the module docstring); idempotent in one
    process. ``identity``: keys of the record that a rerun of the same run shares (with the
    fingerprint of its inputs under :data:`INPUTS`). ``numbered`` (a default folder, not one
    the user named): where the folder holds another run or is being written, the first of
    ``NAME-2``, ``NAME-3``, ... that is free or holds this run; the claim's ``asked`` says so."""
    path = _key(folder)
    if str(path) in _CLAIMS:
        return _CLAIMS[str(path)]
    if not numbered:
        return _claim_one(path, record, identity, force)
    for candidate in _numbered(path):
        if str(candidate) in _CLAIMS:
            continue
        if os.path.lexists(candidate) and not candidate.is_dir():
            continue
        try:
            result = _claim_one(candidate, record, identity, force)
        except _Taken:
            continue
        if candidate != path:
            result.asked = path
        return result
    raise OutputError(f"{path} and the numbered folders up to {path.name}-{MAX_NUMBERED} hold the results of "
                      "other runs; choose another --out or add --force")


def _claim_one(path: Path, record: str | None, identity: Mapping[str, Any] | None, force: bool) -> Claim:
    if os.path.lexists(path) and not path.is_dir():
        raise OutputError(f"{path} exists and is not a folder")
    created = _missing_ancestor(path)
    try:
        path.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=_PROBE) as probe:
            probe.write(b"auv-cosim")
            probe.flush()
    except OSError as exc:
        raise OutputError(f"cannot write into {path}: {exc.strerror or exc}") from None
    result = Claim(path, force=force, created=created)
    try:
        result.fds.append(_lock(path / LOCK, path))
        _CLAIMS[str(path)] = result
        if identity is not None and not force:
            _check_identity(path, record, identity)
        _remove_leftovers(path)
        parent = path.parent
        result.sibling_staging = (not path.is_symlink() and parent != path and os.access(parent, os.W_OK | os.X_OK)
                                  and os.stat(parent).st_dev == os.stat(path).st_dev)
    except BaseException:
        result.release()
        raise
    return result


def check_target(path: Path | str, *, folder: bool) -> None:
    """Refuse an output path that cannot be written, before anything is made or built: an
    entry of the other kind (a file where a folder is wanted, or the reverse), or a nearest
    existing folder above it that is not a folder or not writable."""
    path = _key(path)
    kind = "folder" if folder else "file"
    if os.path.lexists(path):
        if path.is_dir() != folder:
            raise OutputError(f"{path} exists and is not a {kind}")
        where = path if folder else path.parent
        if not os.access(where, os.W_OK | os.X_OK):
            raise OutputError(f"cannot write into {where}: permission denied")
        return
    for parent in path.parents:
        if os.path.lexists(parent):
            if not parent.is_dir():
                raise OutputError(f"cannot write the {kind} {path}: {parent} is not a folder")
            if not os.access(parent, os.W_OK | os.X_OK):
                raise OutputError(f"cannot write the {kind} {path}: {parent} is not writable")
            return


def release_all() -> None:
    """Release every claim of this process (at exit), the last first (a folder inside another
    that was claimed before it goes first)."""
    for c in reversed(list(_CLAIMS.values())):
        c.release()


def _digest(path: Path) -> dict[str, Any]:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for chunk in iter(lambda: fh.read(1 << 20), b""):
            h.update(chunk)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


class Stage:
    """A staging folder: write the results into it under their final names, the record last."""

    def __init__(self, directory: Path, record: str | None, about: Mapping[str, Any] | None = None) -> None:
        self.dir = directory
        self.record = record
        self.about = dict(about or {})   #: what a folder without record says of itself (its inputs, state)
        self.manifest: dict[str, Any] | None = None
        self.data: dict[str, Any] | None = None  #: the record (or hidden list of files) as written

    def path(self, name: str) -> Path:
        """Where to write the file ``name`` (a plain file name)."""
        if self.manifest is not None:
            raise RuntimeError(f"{name}: the record is written; nothing may follow it")
        if Path(name).name != name or name in (LOCK, MANIFEST) or name.startswith("."):
            raise ValueError(f"{name!r} is not a plain result file name")
        return self.dir / name

    def write_text(self, name: str, text: str) -> Path:
        path = self.path(name)
        path.write_text(text)
        return path

    def files(self) -> list[str]:
        return sorted(n for n in os.listdir(self.dir) if n not in (LOCK, MANIFEST, self.record))

    def write_record(self, data: Mapping[str, Any]) -> dict[str, Any]:
        """Write the record (``data`` with the list of files, their sizes and SHA-256)."""
        if self.record is None:
            raise RuntimeError("this folder has no record file")
        self.manifest = {n: _digest(self.dir / n) for n in self.files()}
        full = self.data = {**data, "files": self.manifest}
        (self.dir / self.record).write_text(json.dumps(full, indent=1) + "\n")
        return full

    def seal(self) -> list[str]:
        """The files to commit, record last; writes the hidden manifest of a folder without record."""
        if self.record is None:
            self.manifest = {n: _digest(self.dir / n) for n in self.files()}
            self.data = {**self.about, "files": self.manifest}
            (self.dir / MANIFEST).write_text(json.dumps(self.data, indent=1) + "\n")
            return self.files() + [MANIFEST]
        if self.manifest is None:
            raise RuntimeError(f"the record {self.record} was not written")
        if set(self.files()) != set(self.manifest):
            raise RuntimeError(f"files written after the record {self.record}")
        return self.files() + [self.record]


def _ours(folder: Path) -> tuple[set[str], bool]:
    """The entries of the folder that an earlier commit wrote, and whether that is all of them."""
    listed: set[str] = set()
    names = set(os.listdir(folder))
    for name in RECORDS:
        if name in names:
            old = _read_record(folder / name)
            files = old.get("files") if old else None
            listed |= {name} | (set(files) if isinstance(files, dict) else (_LEGACY if name == "summary.json" else set()))
    if MANIFEST in names:
        old = _read_record(folder / MANIFEST)
        files = old.get("files") if old else None
        listed |= {MANIFEST} | (set(files) if isinstance(files, dict) else set())
    listed &= {n for n in names if (folder / n).is_file() and not (folder / n).is_symlink()}
    beside, inside = _staging_names(folder)
    other = {n for n in names if n not in listed and n != LOCK and not n.startswith((inside, _PROBE))}
    return listed, not other


def _exchange(a: Path, b: Path) -> bool:
    """Swap two folders atomically (Linux renameat2); False where that is not available."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_uint]
    if renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EPERM):
        return False
    raise OSError(code, os.strerror(code), str(b))


def _keeps_previous(c: Claim, stage: Stage) -> bool:
    """Whether the folder's complete run of the same inputs stays: the new one is not complete."""
    if c.force or stage.data is None or stage.data.get(INPUTS) is None or complete(stage.data):
        return False
    old = held_record(c.path, stage.record)
    return old is not None and old.get(INPUTS) == stage.data[INPUTS] and complete(old)


def _commit(c: Claim, stage: Stage) -> None:
    folder = c.path
    names = stage.seal()
    if _keeps_previous(c, stage):
        c.kept = True
        return
    old, only_ours = _ours(folder)
    if stage.dir.parent != folder and only_ours:
        c.fds.append(_lock(stage.dir / LOCK, folder))  # the new folder is locked as the old one was
        if _exchange(stage.dir, folder):
            shutil.rmtree(stage.dir, ignore_errors=True)  # the previous results, now at the staging name
            return
    for name in names:  # the record (or the manifest) last
        os.replace(stage.dir / name, folder / name)
    for name in sorted(old - set(names)):  # stale files of the previous results, after the new record
        try:
            (folder / name).unlink()
        except FileNotFoundError:
            pass


@contextmanager
def staged(folder: Path | str, *, record: str | None = None,
           about: Mapping[str, Any] | None = None) -> Iterator[Stage]:
    """Write results into a staging folder and commit them on leaving the block.

    The folder is claimed if this process has not claimed it yet (and released again at
    the end in that case). Signals are held back until the commit is done, so that a
    complete or partial run that is being written is not lost. An ``OSError`` while
    writing becomes a :class:`WriteError`; the previous results stay as they were. A
    complete earlier run of the same inputs stays if the new one is not complete (the
    claim's ``kept`` says so). ``about``: what a folder without record says of itself in
    its hidden list of files (its :data:`INPUTS`, ``"interrupted"``).
    """
    path = _key(folder)
    implicit = str(path) not in _CLAIMS
    c = claim(path)
    beside, inside = _staging_names(path)
    try:
        with signals.deferred():
            try:
                base = str(path.parent) if c.sibling_staging else str(path)
                directory = Path(tempfile.mkdtemp(prefix=beside if c.sibling_staging else inside, dir=base))
            except OSError as exc:
                raise WriteError(f"cannot write the results to {path}: {exc.strerror or exc}") from None
            try:
                os.chmod(directory, os.stat(path).st_mode & 0o7777)  # the swapped-in folder keeps its mode
            except OSError:
                pass
            stage = Stage(directory, record, about)
            try:
                yield stage
                _commit(c, stage)
            except OSError as exc:
                raise WriteError(f"cannot write the results to {path}: {exc.strerror or exc} "
                                 "(the folder keeps its previous results)") from None
            finally:
                if directory.exists():
                    shutil.rmtree(directory, ignore_errors=True)
    finally:
        if implicit:
            c.release()


def write_rows_csv(path: Path, rows: Sequence[Mapping[str, Any]]) -> Path:
    """Rows of equal keys as CSV with a header row (the keys of the first row)."""
    with open(path, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return Path(path)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


@contextmanager
def replaced(path: Path | str) -> Iterator[Path]:
    """A temporary path beside ``path`` to write; moved to ``path`` with ``os.replace`` when the
    block ends without an error, removed otherwise (signals held back meanwhile)."""
    target = _key(path)
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=target.suffix, dir=target.parent)
        os.fchmod(fd, 0o666 & ~_umask())  # the mode an ordinary new file gets
        os.close(fd)
    except OSError as exc:
        raise WriteError(f"cannot write {target}: {exc.strerror or exc}") from None
    try:
        with signals.deferred():
            try:
                yield Path(tmp)
                os.replace(tmp, target)
            except OSError as exc:
                raise WriteError(f"cannot write {target}: {exc.strerror or exc}") from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def write_file(folder: Path | str, name: str, text: str) -> Path:
    """One text file written atomically (temporary name, then ``os.replace``)."""
    with replaced(_key(folder) / name) as tmp:
        tmp.write_text(text)
    return _key(folder) / name


__all__ = ["LOCK", "MANIFEST", "RECORDS", "INPUTS", "OutputError", "WriteError", "Claim", "claim", "release_all",
           "Stage", "staged", "write_rows_csv", "replaced", "write_file", "fingerprint", "file_digest", "complete",
           "held_record", "check_target"]
