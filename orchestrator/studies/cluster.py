"""The Dask cluster of a batch: a local cluster of worker processes, or an existing
scheduler by address, set up so that nothing about it ends in a traceback or a hang.

* A scheduler address is checked before anything connects: ``tcp://host:port`` (or
  ``host:port``), port 1 to 65535; ``tls://`` (needs certificates this command does not
  configure), ``inproc://`` (only reachable inside the process that made it), other
  schemes and malformed addresses are refused in one line.
* Connecting is bounded by :data:`CONNECT_TIMEOUT_S`, also against a listener that
  accepts the connection and never answers (Dask's own connect would wait for its
  handshake for ever): the handshake is tried first under a hard timeout.
* A local cluster gets at most one worker per core this process may use (each run holds
  a core; more workers only add processes and memory); a larger ``--workers`` is capped
  with a warning. Its scratch folder, which is also the workers' temporary folder and
  local directory (the FMUs they receive and extract), is removed afterwards, also when
  workers were killed.
* With ``quiet``, the cluster's and the workers' log output (connection errors while
  workers shut down) is kept off the terminal.
* The workers ignore SIGINT and SIGHUP: a Ctrl-C in the terminal reaches the whole
  process group, and the front end, not each worker, decides what stops (the workers are
  closed with the cluster). They inherit this from the front end, which ignores the two
  signals itself while the worker processes start (a few seconds); SIGTERM is not touched.
"""
from __future__ import annotations

import asyncio
import logging
import os
import re
import signal
import sys
import tempfile
from contextlib import ExitStack, closing, contextmanager
from typing import Callable, Iterator

from auv_cosim.models.errors import AuvCosimError

#: Longest wait for a scheduler to answer (s).
CONNECT_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"(?:(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)"
                      r":(?P<port>[0-9]{1,5})")
_SCHEMES = {"tls": "needs TLS certificates, which this command does not configure; use tcp://host:port",
            "inproc": "is only reachable inside the process that created it; use tcp://host:port"}
#: Dask settings of a batch's client, scheduler and local workers (the workers get the
#: client's configuration from their nannies, which overrides their environment). The
#: workers' statistical profiler samples every thread's stack every 10 ms; the event loop of
#: every worker and of the scheduler wakes every 20 ms (its "tick" watchdog) and the memory
#: monitor every 100 ms; each wake takes the GIL from the run: about 10,000 thread switches
#: in a 7 s run, 0.3 s of system time and 5-10 % more CPU than the same run in a plain
#: process (measured on a fig4 run); with these settings about 500 switches and the plain
#: process's CPU time.
BATCH_CONFIG = {"distributed.worker.profile.enabled": False, "distributed.admin.tick.interval": "1s",
                "distributed.worker.memory.monitor-interval": "1s", "distributed.admin.system-monitor.interval": "2s"}
#: Loggers of the cluster that print while workers come and go.
_NOISY = ("distributed", "tornado", "asyncio", "bokeh")


class ClusterError(AuvCosimError, ValueError):
    """A scheduler address is malformed or the scheduler cannot be reached."""


def check_address(text: str) -> str:
    """The address in the form Dask takes (``tcp://host:port``), or :class:`ClusterError`."""
    shown = repr(text[:100])
    if not text.strip():
        raise ClusterError("--scheduler '': give an address such as tcp://host:8786")
    match = _ADDRESS.fullmatch(text.strip())
    scheme = (text.split("://", 1)[0].lower() if "://" in text else "tcp")
    if scheme in _SCHEMES:
        raise ClusterError(f"--scheduler {shown}: {scheme}:// {_SCHEMES[scheme]}")
    if scheme != "tcp":
        raise ClusterError(f"--scheduler {shown}: unknown scheme {scheme!r} (use tcp://host:port)")
    if match is None:
        raise ClusterError(f"--scheduler {shown}: not an address of the form tcp://host:port")
    port = int(match["port"])
    if not 1 <= port <= 65535:
        raise ClusterError(f"--scheduler {shown}: port {port} is not between 1 and 65535")
    return f"tcp://{match['host']}:{port}"


def probe(address: str, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Connect to the scheduler and complete Dask's handshake within ``timeout`` seconds."""
    from distributed.comm import connect

    async def handshake() -> None:
        comm = await asyncio.wait_for(connect(address, timeout=timeout), timeout)
        await comm.close()

    try:
        asyncio.run(handshake())
    except (asyncio.TimeoutError, TimeoutError):
        raise ClusterError(f"the Dask scheduler {address} did not answer within {timeout:g} s") from None
    except (OSError, ValueError, TypeError) as exc:
        raise ClusterError(f"cannot reach the Dask scheduler {address}: {exc}") from None


def usable_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def cap_workers(workers: int, warn: Callable[[str], None] | None = None) -> int:
    """``workers``, at most :func:`usable_cores` (with a warning when capped)."""
    cores = usable_cores()
    if workers > cores:
        if warn is not None:
            warn(f"--workers {workers} is more than the {cores} cores of this machine: using {cores} workers")
        return cores
    return workers


def _warn(text: str) -> None:
    print(f"auv-cosim: warning: {text}", file=sys.stderr)


@contextmanager
def _quiet_logs(quiet: bool) -> Iterator[None]:
    """The cluster's loggers at CRITICAL (quiet) or ERROR, restored afterwards."""
    level = logging.CRITICAL if quiet else logging.ERROR
    loggers = [logging.getLogger(n) for n in _NOISY]
    before = [lg.level for lg in loggers]
    for lg in loggers:
        lg.setLevel(max(level, lg.level))
    try:
        yield
    finally:
        for lg, old in zip(loggers, before):
            lg.setLevel(old)


@contextmanager
def _workers_ignore_terminal_signals() -> Iterator[None]:
    """SIGINT and SIGHUP ignored while the worker processes start (they inherit it)."""
    if sys.platform == "win32":  # pragma: no cover
        yield
        return
    taken = (signal.SIGINT, signal.SIGHUP)
    try:
        previous = {s: signal.signal(s, signal.SIG_IGN) for s in taken}
    except ValueError:  # not the main thread: nothing to change
        yield
        return
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@contextmanager
def batch_client(workers: int, scheduler: str | None, *, quiet: bool = False,
                 warn: Callable[[str], None] | None = _warn) -> Iterator[object]:
    """A Dask client on a local cluster of ``workers`` processes, or on ``scheduler``."""
    import dask
    import distributed  # noqa: F401 - its defaults first: leaving the settings' context must not drop them
    with _quiet_logs(quiet), tempfile.TemporaryDirectory(prefix="auv_dask_") as scratch, \
            dask.config.set({"temporary-directory": scratch, **BATCH_CONFIG}), ExitStack() as stack:
        if scheduler is not None:
            client = stack.enter_context(_remote_client(scheduler, warn))
        else:
            client = stack.enter_context(_local_client(cap_workers(workers, warn), scratch, quiet))
        yield client


@contextmanager
def _remote_client(scheduler: str, warn: Callable[[str], None] | None) -> Iterator[object]:
    from distributed import Client
    address = check_address(scheduler)
    probe(address)
    try:
        client = Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot reach the Dask scheduler {address}: {exc}") from None
    with closing(client):
        if warn is not None and not client.scheduler_info().get("workers"):
            warn(f"the Dask scheduler {address} has no workers yet: the runs wait for workers to join")
        yield client


@contextmanager
def _local_client(n: int, scratch: str, quiet: bool) -> Iterator[object]:
    from distributed import Client, LocalCluster
    env = {"DASK_LOGGING__DISTRIBUTED": "critical" if quiet else "error",
           "DASK_LOGGING__TORNADO": "critical", "DASK_LOGGING__ASYNCIO": "critical",
           "TMPDIR": scratch}  # what the workers extract goes with the scratch folder
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)  # read by the worker processes when they start
    try:
        with _workers_ignore_terminal_signals():  # only while the worker processes start
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=":0",
                                   silence_logs=logging.CRITICAL if quiet else logging.ERROR)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    with closing(cluster), closing(Client(cluster)) as client:
        yield client


__all__ = ["CONNECT_TIMEOUT_S", "ClusterError", "check_address", "probe", "usable_cores", "cap_workers",
           "batch_client"]
