"""Sweeps on an existing Dask cluster whose workers cannot read the client's FMU folder
(design §9).

A scheduler and two workers run as separate processes (``python -m dask scheduler``,
``python -m dask worker``), in another working directory, with another TMPDIR and
local directory than the client. The workers share this machine's file system, so to
prove that they never read the client's FMU folder each worker is started with a preload
module that installs an audit hook (PEP 578) in the worker process: any open, listing,
copy or library load of a path inside the client's folder raises PermissionError there
and is written to a log. A task that ran from the client's folder would fail (the
mechanism broken, the sweep fails); the test first checks that the hook does deny such
a read on the workers.
"""
import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auv_cosim.engine.build import FMUS

#: The preload of the workers: the client's folder is out of reach (see the docstring).
DENY = '''
import os, sys
_DENIED = os.path.realpath(os.environ["AUV_TEST_DENIED_FOLDER"])
_LOG = os.environ["AUV_TEST_DENIED_LOG"]
_EVENTS = {"open", "os.listdir", "os.scandir", "ctypes.dlopen", "shutil.copyfile", "shutil.copytree"}

def _hook(event, args):
    if event in _EVENTS and args and isinstance(args[0], (str, bytes, os.PathLike)):
        path = os.path.realpath(os.fsdecode(args[0]))
        if path == _DENIED or path.startswith(_DENIED + os.sep):
            with open(_LOG, "a") as fh:
                fh.write(f"{os.getpid()} {event} {path}\\n")
            raise PermissionError(f"{path}: the client's FMU folder is out of reach of this worker")

sys.addaudithook(_hook)
'''
STARTUP_S = 90.0


def _living_members(pgid: int) -> list[int]:
    """The processes of a process group that have not ended (zombies do not count)."""
    members = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:  # it ended meanwhile
            continue
        if int(fields[2]) == pgid and fields[0] != "Z":
            members.append(int(stat.parent.name))
    return members


def _stop(proc: subprocess.Popen) -> bool:
    """SIGTERM to a process the test started (``dask worker`` then closes its worker
    process itself); SIGKILL to its process group if it has not ended within 30 s or a
    process of its group is still there 10 s later; True if it ended cleanly."""
    clean = True
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            clean = False
    deadline = time.monotonic() + 10.0  # e.g. multiprocessing's resource tracker ends on its own
    while _living_members(proc.pid) and time.monotonic() < deadline:
        time.sleep(0.2)
    if _living_members(proc.pid):
        os.killpg(proc.pid, signal.SIGKILL)
        clean = False
    proc.wait(timeout=30)
    return clean


@pytest.fixture
def remote_cluster(tmp_path):
    """A scheduler and two workers in ``tmp_path/remote``; yields (address, folders)."""
    remote = tmp_path / "remote"
    client_fmus = tmp_path / "client" / "fmus-of-the-client"
    (remote / "tmp").mkdir(parents=True)
    (remote / "deny_client_folder.py").write_text(DENY)
    env = {**os.environ, "TMPDIR": str(remote / "tmp"), "AUV_TEST_DENIED_FOLDER": str(client_fmus),
           "AUV_TEST_DENIED_LOG": str(remote / "denied.log"),
           "DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED": "False"}
    procs = []

    def start(*args: str, log: str) -> subprocess.Popen:
        with open(remote / log, "w") as out:
            proc = subprocess.Popen([sys.executable, "-m", "dask", *args], cwd=remote, env=env, stdout=out,
                                    stderr=subprocess.STDOUT, start_new_session=True)
        procs.append(proc)
        return proc

    try:
        scheduler_file = remote / "scheduler.json"
        start("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
              str(scheduler_file), log="scheduler.log")
        deadline = time.monotonic() + STARTUP_S
        while not scheduler_file.is_file() and time.monotonic() < deadline:
            time.sleep(0.2)
        address = json.loads(scheduler_file.read_text())["address"]
        for k in (1, 2):
            start("worker", address, "--nworkers", "1", "--nthreads", "1", "--no-dashboard", "--name", f"remote-{k}",
                  "--local-directory", str(remote / f"local-{k}"), "--preload", str(remote / "deny_client_folder.py"),
                  log=f"worker-{k}.log")
        from distributed import Client
        with Client(address, timeout="30s") as client:
            client.wait_for_workers(2, timeout=STARTUP_S)
        yield address, remote, client_fmus
    finally:
        clean = [_stop(proc) for proc in reversed(procs)]
    assert all(clean)  # every process ended on SIGTERM, and left none behind
    assert not list((remote / "tmp").glob("auv_*"))  # the workers removed the FMUs they extracted
    assert not list(remote.glob("local-*/*/worker-*"))  # and Dask their local directories (the caches)


def _sweep(*args, cwd):
    return subprocess.run([sys.executable, "-m", "auv_cosim.cli", "sweep", *map(str, args), "--quiet"], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def _rows(folder: Path) -> list[dict]:
    with open(folder / "sweep.csv", newline="") as fh:
        return [{k: v for k, v in row.items() if k != "wall_s"} for row in csv.DictReader(fh)]


def test_a_sweep_on_remote_workers_that_cannot_see_the_client_fmus(remote_cluster, fmu_dir, tmp_path):
    from distributed import Client
    from auv_cosim.studies import fmu_cache
    address, remote, client_fmus = remote_cluster
    shutil.copytree(fmu_dir, client_fmus)
    client_dir = client_fmus.parent
    scen = client_dir / "noisy.toml"
    scen.write_text('[scenario]\nname = "noisy"\nduration = 3.0\n'
                    '[current]\nV_c = 0.4\nbeta_deg = 30.0\nforce_amplitude = 40.0\nmoment_amplitude = 20.0\n'
                    'sigma_V = 0.1\ntime_constant = 5.0\n')
    with Client(address, timeout="30s") as client:  # the hook holds: a worker cannot read the folder
        refused = client.submit(Path.read_bytes, client_fmus / "Vehicle.fmu", pure=False).exception(timeout=60)
    assert isinstance(refused, PermissionError), refused
    (remote / "denied.log").unlink()

    common = [scen, "--vary", "seed=1,2,3,4", "--fmus", client_fmus]
    on_cluster = _sweep(*common, "--scheduler", address, "--out", client_dir / "remote-out", cwd=client_dir)
    assert on_cluster.returncode == 0, on_cluster.stderr
    serial = _sweep(*common, "--workers", "0", "--out", client_dir / "serial-out", cwd=client_dir)
    assert serial.returncode == 0, serial.stderr
    rows = _rows(client_dir / "remote-out")
    assert rows == _rows(client_dir / "serial-out")  # bit for bit (the CSV holds every digit of a float)
    assert len(rows) == 4 and all(not r["error"] for r in rows)
    assert len({r["total_sae"] for r in rows}) == 4  # the seeds matter: the comparison is not of constants
    assert not (remote / "denied.log").exists()

    # each worker holds the FMUs of the build, under the SHA-256 of the client's bytes
    expected = {hashlib.sha256((client_fmus / f"{spec.name}.fmu").read_bytes()).hexdigest() for spec in FMUS}
    for k in (1, 2):
        held = {p.stem for p in (remote / f"local-{k}").rglob(f"{fmu_cache.CACHE_FOLDER}/objects/*.fmu")}
        assert held == expected, k

    # a second command with the same FMUs: nothing is sent to the workers again (nor by the
    # tuning below), and a cache
    # that a cleaner emptied meanwhile is written again from the bytes the workers hold
    for cache in remote.rglob(fmu_cache.CACHE_FOLDER):
        shutil.rmtree(cache)
    again = _sweep(*common, "--scheduler", address, "--out", client_dir / "remote-again", cwd=client_dir)
    assert again.returncode == 0, again.stderr
    assert _rows(client_dir / "remote-again") == rows
    assert {p.stem for p in remote.rglob(f"{fmu_cache.CACHE_FOLDER}/objects/*.fmu")} == expected
    # tune: the array and its confirmation on the same workers, equal to a serial tuning
    tuned = {}
    for how, option in (("remote", ["--scheduler", address]), ("serial", ["--workers", "0"])):
        proc = subprocess.run([sys.executable, "-m", "auv_cosim.cli", "tune", str(scen), "--controller", "pid",
                               *option, "--fmus", str(client_fmus), "--out", str(client_dir / f"tune-{how}"),
                               "--json"], cwd=client_dir, capture_output=True, text=True, timeout=600)
        assert proc.returncode == 0, proc.stderr
        tuned[how] = json.loads(proc.stdout)
    assert tuned["remote"]["runs"] == tuned["serial"]["runs"] and len(tuned["remote"]["runs"]) == 9
    assert tuned["remote"]["confirmation_response"] == tuned["serial"]["confirmation_response"] is not None

    with Client(address, timeout="30s") as client:
        received = client.run(fmu_cache.received)
    assert len(received) == 2
    assert all(sorted(digests) == sorted(expected) for digests in received.values()), received


# --------------------------------------------------------------------------- the cache of a worker

def test_the_cache_keeps_each_content_once_and_refuses_wrong_bytes(tmp_path):
    from auv_cosim.studies import fmu_cache
    root = tmp_path / "cache"
    a, b = b"first FMU", b"second FMU"
    path = fmu_cache.store(root, fmu_cache.digest_of(a), a)
    assert path.name == f"{fmu_cache.digest_of(a)}.fmu" and path.read_bytes() == a
    assert fmu_cache.store(root, fmu_cache.digest_of(a), a) == path  # there already
    with pytest.raises(fmu_cache.FmuCacheError, match="do not match their SHA-256"):
        fmu_cache.store(root, fmu_cache.digest_of(a), b)
    fmus = (("Alpha", fmu_cache.digest_of(a)), ("Beta", fmu_cache.digest_of(b)))
    with pytest.raises(fmu_cache.FmuCacheError, match=f"FMU Beta \\(SHA-256 {fmu_cache.digest_of(b)}\\) is not in"):
        fmu_cache.folder_of(root, fmus)
    fmu_cache.store(root, fmu_cache.digest_of(b), b)
    folder = fmu_cache.folder_of(root, fmus)
    assert (folder / "Alpha.fmu").read_bytes() == a and (folder / "Beta.fmu").read_bytes() == b
    assert fmu_cache.folder_of(root, fmus) == folder  # made once: the same path for every task
    assert fmu_cache.folder_of(root, fmus[:1]) != folder
    assert sorted(p.name for p in (root / "objects").iterdir()) == sorted(f"{d}.fmu" for _, d in fmus)
    # a cleaner removed files: the set is made again, the missing content stored from what recover gives
    (folder / "Alpha.fmu").unlink()
    (root / "objects" / f"{fmu_cache.digest_of(b)}.fmu").unlink()
    with pytest.raises(fmu_cache.FmuCacheError, match="FMU Beta"):
        fmu_cache.folder_of(root, fmus, recover=lambda digest: None)
    assert fmu_cache.folder_of(root, fmus, recover={fmu_cache.digest_of(b): b}.get) == folder
    assert (folder / "Alpha.fmu").read_bytes() == a and (folder / "Beta.fmu").read_bytes() == b


def test_fmus_the_workers_cannot_take_are_one_error_naming_the_folder(fmu_dir):
    from auv_cosim.studies.sweep import BatchPool, RunSpec, SweepError

    class Refusing:  # a cluster whose workers cannot unpickle the plugin (no auv-cosim there)
        def register_plugin(self, plugin, name):
            raise ModuleNotFoundError("No module named 'auv_cosim'")

    spec = RunSpec("one", object(), str(fmu_dir))
    with pytest.raises(SweepError, match=f"sending the FMUs of {fmu_dir} to the Dask workers failed: "
                                         "ModuleNotFoundError: No module named 'auv_cosim'"):
        BatchPool(2)._ship(Refusing(), [spec])
