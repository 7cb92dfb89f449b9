"""Where a workspace map runs: Dask's local schedulers, a ``LocalCluster`` or a
``dask.distributed`` scheduler, with a bounded number of graphs in flight and progress lines.

A run is a sequence of small graphs (one per chunk of blocks, see
:func:`derive.studies.workspace.chunk_graphs`); :class:`Runner` computes them and yields their
values in order, keeping at most ``in_flight`` graphs submitted, so the scheduler's task graph
stays the same size whatever the number of samples. A scheduler address is checked before it
is used: it must be well formed and answer dask.distributed's handshake within
``SCHEDULER_TIMEOUT`` seconds, or the run stops with one line naming it.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import ipaddress
import math
import os
import re
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from derive.model.text import one_line, shown
from derive.studies.workspace_records import CHUNK_BLOCKS, WorkspaceError

LOCAL_SCHEDULERS = ("synchronous", "threads")
SCHEDULER_TIMEOUT = 60.0  # s: connecting to a scheduler and waiting for its first worker
BLOCKS_PER_THREAD = 2  # blocks in flight per cluster thread, in whole graphs of CHUNK_BLOCKS
MIN_GRAPHS_IN_FLIGHT = 2  # the next graph is queued while one finishes
PROGRESS_SECONDS = 10.0  # s between progress lines
_DISTRIBUTED_SCHEMES = ("tcp", "tls", "ws", "wss")
_NETWORK_ADDRESS = re.compile(
    r"(?:(?P<scheme>[a-z]+)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9.-]*[A-Za-z0-9])?)"
    r":(?P<port>[0-9]{1,5})")
_INPROC_ADDRESS = re.compile(r"inproc://[^/\s]+/[0-9]+/[0-9]+")  # a cluster in this process


def checked_address(scheduler: str) -> str:
    """``scheduler`` if it is an address dask.distributed can connect to, else WorkspaceError.

    Accepted: ``[scheme://]host:port`` with scheme tcp (the default), tls, ws or wss, host a
    name, an IPv4 address or a bracketed IPv6 address, port 1–65535; and ``inproc://…``
    addresses of a cluster in this process.
    """
    expected = (f"scheduler {shown(scheduler)}: expected 'threads', 'synchronous' or the address of "
                "a dask.distributed scheduler, such as tcp://host:8786")
    if _INPROC_ADDRESS.fullmatch(scheduler):
        return scheduler
    match = _NETWORK_ADDRESS.fullmatch(scheduler)
    if match is None or (match["scheme"] or "tcp") not in _DISTRIBUTED_SCHEMES:
        raise WorkspaceError(expected)
    if not 1 <= int(match["port"]) <= 65535:
        raise WorkspaceError(f"{expected} (port {match['port']} is not in 1..65535)")
    if match["host"].startswith("["):
        try:
            ipaddress.IPv6Address(match["host"][1:-1])
        except ValueError:
            raise WorkspaceError(f"{expected} ({shown(match['host'])} is not an IPv6 address)") from None
    return scheduler


def probe_scheduler(address: str, timeout: float) -> None:
    """Return once ``address`` answers as a dask.distributed scheduler, within ``timeout`` s.

    dask.distributed waits without end for a server that accepts and never answers (its
    handshake has no time-out), so the handshake and an ``identity`` request run here first,
    in a thread of their own, under one deadline. Raises WorkspaceError (one line naming the
    address) on silence, a refused connection or an answer in another protocol.
    """
    outcome: list[Any] = []

    def ask() -> None:
        try:
            outcome.append(asyncio.run(asyncio.wait_for(_identity(address), timeout)))
        except BaseException as error:  # noqa: BLE001 - handed to the caller's thread below
            outcome.append(error)

    thread = threading.Thread(target=ask, name="derive-scheduler-probe", daemon=True)
    thread.start()
    thread.join()
    answer = outcome[0]
    where = f"scheduler {shown(address)}"
    if isinstance(answer, TimeoutError):
        raise WorkspaceError(f"{where}: no answer within {timeout:g} s; expected a running "
                             "dask.distributed scheduler at that address")
    if isinstance(answer, OSError):
        raise WorkspaceError(f"{where}: cannot connect ({one_line(answer)})")
    if isinstance(answer, BaseException):
        raise WorkspaceError(f"{where} does not answer as a dask.distributed scheduler "
                             f"({type(answer).__name__}: {one_line(answer)})")
    if not (isinstance(answer, dict) and answer.get("type") == "Scheduler"):
        raise WorkspaceError(f"{where} answers, but is not a dask.distributed scheduler")


async def _identity(address: str) -> Any:
    from distributed.comm import connect

    comm = await connect(address)
    try:
        await comm.write({"op": "identity", "reply": True})
        return await comm.read()
    finally:
        comm.abort()


def usable_cores() -> int:
    """Cores this process may run on (its CPU affinity where the system has one)."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def local_workers(requested: int, report: Callable[[str], None]) -> int:
    """Worker processes to start for ``--workers requested``: at most one per usable core
    (a worker is single-threaded and each is a process of about 120 MB), saying so when capped."""
    cores = usable_cores()
    if requested <= cores:
        return requested
    report(f"--workers {requested}: this machine has {cores} cores; starting {cores} workers "
           "(one per core: more only share the cores and cost about 120 MB each)")
    return cores


class Runner:
    """Computes a run's graphs on one scheduler and yields their values in order.

    ``parallel`` is the number of blocks the scheduler evaluates at once, for the time
    estimate: 1 for Dask's local schedulers (the threaded one holds the GIL between the
    generated code's NumPy calls, so it matches one core), the number of worker threads on a
    cluster.
    """

    def __init__(self, scheduler: str, client: Any = None):
        self.scheduler = scheduler
        self.client = client
        self.parallel = 1 if client is None else max(1, sum(client.nthreads().values()))

    @property
    def in_flight(self) -> int:
        """Graphs submitted at once: BLOCKS_PER_THREAD blocks per cluster thread, at least two graphs."""
        return max(MIN_GRAPHS_IN_FLIGHT, math.ceil(self.parallel * BLOCKS_PER_THREAD / CHUNK_BLOCKS))

    def results(self, graphs: Iterable[Any]) -> Iterator[Any]:
        """The graphs' values, in the order given; a graph is built only when it is submitted."""
        if self.client is None:
            for graph in graphs:
                yield graph.compute(scheduler=self.scheduler)
            return
        graphs = iter(graphs)
        pending = collections.deque(self.client.compute(graph) for graph in _take(graphs, self.in_flight))
        try:
            while pending:
                value = pending.popleft().result()
                pending.extend(self.client.compute(graph) for graph in _take(graphs, 1))
                yield value
        finally:
            self.client.cancel(list(pending))


def _take(items: Iterator[Any], count: int) -> list[Any]:
    return [item for _, item in zip(range(count), items)]


@contextlib.contextmanager
def runner(scheduler: str | None, workers: int, timeout: float, report: Callable[[str], None],
           progress: bool) -> Iterator[Runner]:
    """The :class:`Runner` for a scheduler name or address, or ``workers`` local processes.

    ``timeout`` (s) bounds connecting to an address and waiting for its first worker. The
    cluster or client is closed on leaving.
    """
    if scheduler is None and workers == 0:
        scheduler = "threads"
    if scheduler in LOCAL_SCHEDULERS:
        yield Runner(scheduler)
        return
    if scheduler is not None:
        scheduler = checked_address(scheduler)
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise WorkspaceError("a cluster needs dask.distributed: pip install 'derive[scale]'") from None
    with contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(LocalCluster(
                n_workers=local_workers(workers, report), threads_per_worker=1, processes=True,
                dashboard_address=":0"))
            client = stack.enter_context(Client(cluster))
        else:
            if not scheduler.startswith("inproc://"):
                probe_scheduler(scheduler, timeout)
            client = stack.enter_context(Client(scheduler, timeout=timeout))
            try:
                client.wait_for_workers(1, timeout=timeout)
            except TimeoutError:
                raise WorkspaceError(f"scheduler {shown(scheduler)} has no workers (waited "
                                     f"{timeout:g} s); expected dask workers connected to it") from None
        if progress:
            report(f"dashboard: {client.dashboard_link}")
        yield Runner("distributed", client)


class Progress:
    """Progress lines of a run: the estimate at the start, then the share done and the time left
    (from the throughput so far) at most every ``every`` seconds, and the total at the end."""

    def __init__(self, samples: int, report: Callable[[str], None] | None, every: float = PROGRESS_SECONDS):
        self.samples, self.report, self.every = samples, report, every
        self.started = self.last = time.monotonic()

    def start(self, line: str) -> None:
        self.started = self.last = time.monotonic()
        if self.report is not None:
            self.report(line)

    def advance(self, done: int) -> None:
        """``done`` of the samples are merged."""
        now = time.monotonic()
        if self.report is None or (done < self.samples and now - self.last < self.every):
            return
        self.last, elapsed = now, now - self.started
        share = f"{100 * done / self.samples:.0f}% ({done:,} of {self.samples:,} samples)"
        if done == self.samples:
            self.report(f"workspace: {share} in {duration(elapsed)}")
        else:
            left = elapsed * (self.samples - done) / done
            self.report(f"workspace: {share}, {duration(elapsed)} elapsed, about {duration(left)} left")


def duration(seconds: float) -> str:
    """A duration for a message: ``0.4 s``, ``12 min``, ``3.1 h``, ``4.2 days``, ``3.5 years``."""
    units = (("years", 365.25 * 86400), ("days", 86400.0), ("h", 3600.0), ("min", 60.0))
    unit, size = next(((unit, size) for unit, size in units if seconds >= 2 * size), ("s", 1.0))
    value = seconds / size
    return f"{value:.2g} {unit}" if value < 10 else f"{value:.0f} {unit}"
