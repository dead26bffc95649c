"""Batch work items on a Ray cluster, the driver the only writer: :func:`ray_map`.

Each worker is a Ray actor that builds its work function once (``make_worker()``, e.g. loading a
checkpoint) and then runs items one at a time; the driver hands each actor its next item when the
last one is back and yields the results as they come, so it alone writes them (appends, manifests)
exactly as a local run does. A worker process lost mid-item is restarted by Ray and the item run
again (``max_restarts``, ``max_task_retries``); a driver killed and started again resumes from
what it had written, since it only ever writes finished items.

Data reach the workers through shared paths (the dataset and checkpoint folders every node must
see), not the object store: the items are small names, and each worker reads what it needs.
``ray`` is an optional dependency (``pip install -e .[ray]``).
"""
from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

RETRIES = 3   # restarts of a lost worker, and runs of its item


class ClusterError(RuntimeError):
    """Ray is missing or the cluster cannot be reached; the message is one line."""


def connect(address: str, workers: int) -> None:
    """Join the Ray cluster at ``address`` ("auto": the one this machine belongs to; "local": start
    one here with ``workers`` CPUs) unless this process already has. ClusterError otherwise."""
    try:
        import ray  # Ray is optional and slow to import: loaded only when used
    except ImportError:
        raise ClusterError("--ray needs Ray: pip install -e .[ray]") from None
    if ray.is_initialized():
        return
    try:
        if address == "local":
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
        else:
            ray.init(address=address, log_to_driver=False)
    except (ConnectionError, RuntimeError, ValueError) as exc:
        raise ClusterError(f"--ray {address}: cannot join the cluster ({type(exc).__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else ''})") from None


class _Worker:
    """A Ray actor's body: the work function, built once, then one item at a time."""

    def __init__(self, make_worker: Callable[[], Callable]):
        self.fn = make_worker()

    def run(self, item):
        return self.fn(item)


def ray_map(make_worker: Callable[[], Callable], items: Iterable, workers: int, threads: int = 1) -> Iterator:
    """The results of ``fn(item)`` for every item, as they finish, computed by ``workers`` Ray actors
    of ``threads`` CPUs each, each with ``fn = make_worker()`` (picklable). Items go out in order, one
    per actor at a time, so an actor mostly keeps what it loaded for the previous item."""
    import ray  # (connect() has checked it is there)
    actor = ray.remote(num_cpus=threads, max_restarts=RETRIES, max_task_retries=RETRIES)(_Worker)
    pool = [actor.remote(make_worker) for _ in range(workers)]
    todo = iter(items)
    running = {}
    for a in pool:
        item = next(todo, None)
        if item is None:
            break
        running[a.run.remote(item)] = a
    try:
        while running:
            done, _ = ray.wait(list(running), num_returns=1)
            a = running.pop(done[0])
            item = next(todo, None)
            if item is not None:
                running[a.run.remote(item)] = a
            try:
                yield ray.get(done[0])
            except ray.exceptions.RayTaskError as exc:   # the item's own error, as a local run raises it
                raise exc.cause from None
    finally:
        for a in pool:
            ray.kill(a)
