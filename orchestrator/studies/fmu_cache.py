"""FMUs that travel with the work (design §9): their bytes go to each Dask worker once and
stay there in a cache addressed by content; a task names the FMUs it needs by SHA-256,
never by a path of the client.

* Client side, :func:`manifest` names the FMUs read from the client's folder (every
  FMU of the build, :func:`shipped_names`) by the SHA-256 of their bytes; :func:`ship`
  registers one :class:`FmuShipment` worker plugin per FMU content with the scheduler,
  named by the digest and idempotent: the scheduler sends it to every worker there is and to every
  worker that joins later (a restarted one too), once, and a second command with the same
  FMUs sends nothing to the workers again.
* Worker side, the plugin writes the bytes (checked against their digest) to
  ``<the worker's local directory>/auv-cosim-fmus/objects/<sha256>.fmu``;
  :func:`run_from_cache` puts the FMUs of a task under their names in a folder of that
  cache (hard links, or copies where links are not possible) and runs the task with that
  folder in place of the client's. The folder's path does not change between tasks, so
  what a worker extracted from it stays in use for the life of the worker. The plugin
  keeps the bytes in the worker's memory too: a cache file that vanishes (a cleaner of
  the temporary folder) is written again from them.

The cache goes with the worker's local directory (Dask removes it when the worker ends);
the folders the worker extracted the FMUs to are removed when it closes (the plugin's
teardown).
"""
from __future__ import annotations

import dataclasses
import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

from distributed.diagnostics.plugin import WorkerPlugin

#: A batch's FMUs: (model name, SHA-256 of the FMU file) pairs, sorted by name.
Manifest = tuple[tuple[str, str], ...]
#: The cache's folder in a worker's local directory.
CACHE_FOLDER = "auv-cosim-fmus"
#: Prefix of the plugins' names (the digest follows).
PLUGIN_PREFIX = "auv-cosim-fmu-"
#: Digests this process received as a worker, in order (one twice: it was sent twice).
_RECEIVED: list[str] = []


class FmuCacheError(RuntimeError):
    """An FMU a task needs is not in the worker's cache, or its bytes do not match their digest."""


def digest_of(data: bytes) -> str:
    """The SHA-256 of ``data`` in hex."""
    return hashlib.sha256(data).hexdigest()


def read_fmus(fmu_dir: Path, names: Iterable[str]) -> dict[str, bytes]:
    """The bytes of ``<fmu_dir>/<name>.fmu`` for each name, by name."""
    return {name: (Path(fmu_dir) / f"{name}.fmu").read_bytes() for name in sorted(set(names))}


def manifest(blobs: dict[str, bytes]) -> Manifest:
    """The (name, SHA-256) pairs of FMU bytes by name."""
    return tuple((name, digest_of(data)) for name, data in sorted(blobs.items()))


class FmuShipment(WorkerPlugin):
    """The bytes of one FMU, stored in each worker's cache when the plugin reaches it."""

    idempotent = True  # registered again with the same name (the same content): not sent again

    def __init__(self, digest: str, data: bytes) -> None:
        self.digest, self.data = digest, data

    @property
    def name(self) -> str:
        return PLUGIN_PREFIX + self.digest

    def setup(self, worker: Any) -> None:
        # the worker keeps the bytes too (in this plugin): a file that vanishes from the
        # cache is written again from them (:func:`run_from_cache`)
        store(cache_root(worker.local_directory), self.digest, self.data)
        _RECEIVED.append(self.digest)

    def teardown(self, worker: Any) -> None:
        """The worker closes: the folders its FMUs were extracted to go too (the cache
        goes with the worker's local directory)."""
        from ..engine.master import cleanup_extracted
        cleanup_extracted()


def ship(client: Any, blobs: dict[str, bytes], shipped: set[str]) -> None:
    """Register a :class:`FmuShipment` with the scheduler of ``client`` for each FMU content
    not in ``shipped`` (the digests registered before by this caller; added to it)."""
    for name, digest in manifest(blobs):
        if digest not in shipped:
            plugin = FmuShipment(digest, blobs[name])
            client.register_plugin(plugin, name=plugin.name)
            shipped.add(digest)


def cache_root(local_directory: str | os.PathLike) -> Path:
    """The cache folder in a worker's local directory."""
    return Path(local_directory) / CACHE_FOLDER


def store(root: Path, digest: str, data: bytes) -> Path:
    """``objects/<digest>.fmu`` under ``root``, written (atomically) unless it is there."""
    if digest_of(data) != digest:
        raise FmuCacheError(f"FMU bytes do not match their SHA-256 {digest}")
    target = root / "objects" / f"{digest}.fmu"
    if target.is_file() and target.stat().st_size == len(data):
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".part")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.chmod(tmp, 0o444)  # read-only: a hard link to it never changes it
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def folder_of(root: Path, fmus: Manifest, recover: Callable[[str], bytes | None] | None = None) -> Path:
    """A folder of ``root`` that holds the FMUs of ``fmus`` under their names, made once
    (again if a file of it vanished, e.g. to a cleaner of the temporary folder); an FMU
    missing from the cache is stored again from ``recover(digest)`` where that gives it."""
    folder = root / "sets" / digest_of(repr(fmus).encode())[:32]
    if all((folder / f"{name}.fmu").is_file() for name, _ in fmus):
        return folder
    for name, digest in fmus:
        if not (root / "objects" / f"{digest}.fmu").is_file():
            data = recover(digest) if recover is not None else None
            if not data:
                raise FmuCacheError(f"FMU {name} (SHA-256 {digest}) is not in this worker's cache {root}")
            store(root, digest, data)
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=folder.parent, prefix=".part-"))
    try:
        for name, digest in fmus:
            source, target = root / "objects" / f"{digest}.fmu", staging / f"{name}.fmu"
            try:
                os.link(source, target)
            except OSError:  # a file system without hard links
                shutil.copyfile(source, target)
        shutil.rmtree(folder, ignore_errors=True)  # an incomplete one
        os.replace(staging, folder)
    except OSError:
        shutil.rmtree(staging, ignore_errors=True)
        if not folder.is_dir():  # another task of this worker made it first: that one stands
            raise
    return folder


def run_from_cache(task: Callable[[Any], Any], spec: Any, fmus: Manifest) -> Any:
    """Run ``task(spec)`` in a Dask worker with the spec's ``fmu_dir`` replaced by the
    folder of this worker's cache that holds ``fmus`` (an FMU that vanished from the
    cache is stored again from the plugin that brought it)."""
    from distributed import get_worker
    worker = get_worker()

    def recover(digest: str) -> bytes | None:
        return getattr(worker.plugins.get(PLUGIN_PREFIX + digest), "data", None)

    folder = folder_of(cache_root(worker.local_directory), fmus, recover)
    return task(dataclasses.replace(spec, fmu_dir=str(folder)))


def received() -> list[str]:
    """The digests of the FMUs this worker process received, in order (run on a worker)."""
    return list(_RECEIVED)


def client_folders(specs: Sequence[Any]) -> list[str]:
    """The client's FMU folders of the specs, each once, in the order first met."""
    return list(dict.fromkeys(spec.fmu_dir for spec in specs))


def shipped_names() -> list[str]:
    """The FMUs a batch sends: every FMU of the build (:data:`auv_cosim.engine.build.FMUS`),
    so that the content sent does not depend on the batch (each goes to a worker once)."""
    from ..engine.build import FMUS
    return [spec.name for spec in FMUS]


__all__ = ["Manifest", "FmuShipment", "FmuCacheError", "digest_of", "read_fmus", "manifest", "ship", "cache_root",
           "store", "folder_of", "run_from_cache", "received", "client_folders",
           "shipped_names"]
