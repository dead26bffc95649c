"""Batch work items on a Ray cluster, the driver the only writer: :func:`ray_map`.

Each worker is a Ray actor that builds its work function once (``make_worker()``, e.g. loading a
checkpoint) and then runs items one at a time; the driver hands each actor its next item when the
last one is back and yields the results as they come, so it alone writes them (appends, manifests)
exactly as a local run does. A worker process lost mid-item is restarted by Ray and the item run
again (``max_restarts``, ``max_task_retries``); a driver killed and started again resumes from
what it had written, since it only ever writes finished items.

Inputs reach the workers through shared paths (the dataset and checkpoint folders every node must
see): the items are small names, and each worker reads what it needs. Results come back through
Ray's object store, so only the driver needs to see the output folder. ``ray`` is an optional
dependency (``pip install -e .[ray]``).
"""
from __future__ import annotations

import socket
from collections.abc import Callable, Iterable, Iterator
from functools import partial

RETRIES = 3   # restarts of a lost worker, and runs of its item
REACH_SECONDS = 10.0   # how long an explicit HOST:PORT may take to answer before --ray gives up


class ClusterError(RuntimeError):
    """Ray is missing or the cluster cannot be reached; the message is one line."""


def connect(address: str, cpus: int) -> None:
    """Join the Ray cluster at ``address`` ("auto": the one this machine belongs to; "local": start
    one here with ``cpus`` CPUs: the workers times their threads) unless this process already has.
    ClusterError otherwise."""
    try:
        import ray  # Ray is optional and slow to import: loaded only when used
    except ImportError:
        raise ClusterError("--ray needs Ray: pip install -e .[ray]") from None
    if ray.is_initialized():
        return
    if address not in ("auto", "local"):
        check_reachable(address)
    try:
        if address == "local":
            ray.init(num_cpus=cpus, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ClusterError(f"--ray {address}: cannot join the cluster ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''})") from None


def check_reachable(address: str, seconds: float = REACH_SECONDS) -> None:
    """ClusterError unless something answers at ``address`` ("HOST:PORT" or "ray://HOST:PORT") within
    ``seconds``: Ray itself would wait minutes on an address that does not answer."""
    host, sep, port = address.removeprefix("ray://").rpartition(":")
    if not sep or not port.isdigit():
        raise ClusterError(f"--ray {address}: not an address (give auto, local or HOST:PORT)")
    try:
        socket.create_connection((host, int(port)), timeout=seconds).close()
    except OSError as exc:
        raise ClusterError(f"--ray {address}: nothing answers there within {seconds:g} s ({exc.strerror or exc})") from None


def stateless(fn: Callable) -> Callable[[], Callable]:
    """A ``make_worker`` for :func:`ray_map` whose work function needs no state: it is ``fn`` itself
    (picklable: a module-level function or a functools.partial of one)."""
    return partial(_itself, fn)


def _itself(fn: Callable) -> Callable:
    return fn


class _Worker:
    """A Ray actor's body: the work function, built once, then one item at a time."""

    def __init__(self, make_worker: Callable[[], Callable]):
        self.fn = make_worker()

    def run(self, item):
        return self.fn(item)


def ray_map(make_worker: Callable[[], Callable], items: Iterable, workers: int, threads: int = 1) -> Iterator:
    """``(item, fn(item))`` for every item, as they finish, computed by ``workers`` Ray actors of
    ``threads`` CPUs each, each with ``fn = make_worker()`` (picklable). Items go out in order, one
    per actor at a time, so an actor mostly keeps what it loaded for the previous item."""
    import ray  # (connect() has checked it is there)
    largest = max((n["Resources"].get("CPU", 0) for n in ray.nodes() if n.get("Alive")), default=0)
    if largest < threads:   # Ray would wait for such a node for ever
        raise ClusterError(f"--ray: an actor of {threads} thread(s) needs a node with {threads} CPUs; the cluster's "
                           f"largest has {largest:g} (lower --threads)")
    actor = ray.remote(num_cpus=threads, max_restarts=RETRIES, max_task_retries=RETRIES)(_Worker)
    pool = [actor.remote(make_worker) for _ in range(workers)]
    todo = iter(items)
    running = {}   # object ref -> (actor, item)
    end = object()
    for a in pool:
        item = next(todo, end)
        if item is end:
            break
        running[a.run.remote(item)] = (a, item)
    try:
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            a, finished = running.pop(done[0])
            item = next(todo, end)
            if item is not end:
                running[a.run.remote(item)] = (a, item)
            try:
                yield finished, ray.get(done[0])
            except ray.exceptions.RayTaskError as exc:   # the item's own error, as a local run raises it
                raise exc.cause from None
    finally:
        for a in pool:
            ray.kill(a)
