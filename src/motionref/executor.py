"""One executor for every batch job: serial, a process pool, or Ray — same results in item order.

`run_batch(fn, items)` calls ``fn(item)`` for every item and returns one `Outcome` per item, in
item order, whatever ran them. Work is sent in chunks (a chunk is a few items, so the per-task
overhead stays small against the work and a worker holds one chunk, not the dataset). An
exception inside ``fn`` becomes that item's ``error`` (a one-line message); the other items go
on. ``fn`` and the items must be picklable for ``jobs > 1`` or Ray: a top-level function, or a
`functools.partial` of one.

Nothing about the run (timings, worker ids, completion order) reaches the outcomes, so a JSON
report or a written file built from them is byte-identical across executors and job counts.

With Ray on a cluster (``ray_address``), inputs and outputs must be on a file system every node
sees.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

from motionref.errors import UsageError
from motionref.io.guard import parent_alive, watch_parent

T = TypeVar("T")
R = TypeVar("R")

EXECUTORS = ("process", "ray")


class ExecutorError(UsageError):
    """The executor cannot run (unknown name, Ray missing or unreachable): a usage error."""


@dataclass(frozen=True)
class PoolOptions:
    """How the work is cut and the workers start: ``chunk_size`` items per task (None: about 4
    chunks per worker, at most 64 items); ``start_method`` of worker processes (None:
    `default_start_method`, ``fork`` when this process runs no other thread, else
    ``forkserver``; pass ``forkserver`` for work that must not inherit this process's state,
    an OpenGL context for one)."""

    chunk_size: int | None = None
    start_method: str | None = None


@dataclass(frozen=True)
class Outcome(Generic[R]):
    """What one item gave: its ``value``, or ``error`` (a message) when ``fn`` raised."""

    name: str
    value: R | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        return self.error is None


def error_message(exc: BaseException) -> str:
    """One line for a failed item: the message of the user-facing errors, else type and message."""
    text = str(exc).strip() or type(exc).__name__
    if not isinstance(exc, (ValueError, OSError, KeyError, LookupError)):
        text = f"{type(exc).__name__}: {text}"
    return text.splitlines()[0] if text else type(exc).__name__


def _run_chunk(fn: Callable[[Any], Any], chunk: list[tuple[int, str, Any]]) -> list[tuple[int, Outcome[Any]]]:
    """Run one chunk in a worker (or in this process); never raises for an item's failure."""
    done: list[tuple[int, Outcome[Any]]] = []
    for index, name, item in chunk:
        if not parent_alive():  # the batch's process is gone: nobody wants the rest
            os._exit(1)
        try:
            done.append((index, Outcome(name, value=fn(item))))
        except Exception as exc:  # one bad item never stops the others
            done.append((index, Outcome(name, error=error_message(exc))))
    return done


_INHERITED: dict[int, list[tuple[int, str, Any]]] = {}
"""The items of each batch whose workers are forked, by batch token (set before the pool forks
them; one entry per batch, so batches run from several threads at once keep their own)."""


def _run_inherited_chunk(fn: Callable[[Any], Any], token: int, indexes: list[int]) -> list[tuple[int, Outcome[Any]]]:
    """`_run_chunk` in a forked worker on the items it inherited: only their indexes cross the
    pipe, not the items (a converted pickle's arrays, 50 MB for 100 motions, were pickled to
    workers that already held them)."""
    return _run_chunk(fn, [_INHERITED[token][i] for i in indexes])


def _run_ray_chunk(fn: Callable[[Any], Any], chunk: list[tuple[int, str, Any]],
                   driver: int | None) -> list[tuple[int, Outcome[Any]]]:
    """`_run_chunk` in a Ray worker; on a local Ray the worker dies with the ``driver`` process."""
    if driver is not None:
        watch_parent(driver)
    return _run_chunk(fn, chunk)


def chunk_items(count: int, workers: int, chunk_size: int | None = None) -> list[range]:
    """Index ranges of the chunks: ``chunk_size`` items each, or about 4 chunks per worker
    (at most 64 items) so that the pool balances and progress moves."""
    if count == 0:
        return []
    size = chunk_size or max(1, min(64, math.ceil(count / (max(1, workers) * 4))))
    return [range(start, min(count, start + size)) for start in range(0, count, size)]


def run_batch(
    fn: Callable[[T], R],
    items: Sequence[T],
    *,
    names: Sequence[str] | None = None,
    jobs: int = 1,
    executor: str = "process",
    ray_address: str | None = None,
    progress: Callable[[str], None] | None = None,
    pool: PoolOptions = PoolOptions(),
) -> list[Outcome[R]]:
    """``fn(item)`` for every item; returns the outcomes in item order.

    ``executor``: ``process`` (``jobs`` worker processes; ``jobs=1`` runs here, in order) or
    ``ray`` (``ray.init(address=ray_address)``, or a local Ray with ``jobs`` CPUs when no address
    is given). ``names`` label the items in outcomes and progress (default: their index).
    ``progress(name)`` is called in this process once per finished item; ``pool`` tunes the
    chunk size and how worker processes start (`PoolOptions`).
    """
    chunk_size, start_method = pool.chunk_size, pool.start_method
    if executor not in EXECUTORS:
        raise ExecutorError(f"unknown executor {executor!r}; use 'process' or 'ray'")
    if jobs < 1:
        raise ExecutorError(f"--jobs must be at least 1 (got {jobs})")
    labels = [str(i) for i in range(len(items))] if names is None else [str(n) for n in names]
    if len(labels) != len(items):
        raise ExecutorError(f"{len(labels)} names for {len(items)} items")
    tagged = [(i, labels[i], item) for i, item in enumerate(items)]
    outcomes: list[Outcome[R] | None] = [None] * len(items)

    def collect(done: list[tuple[int, Outcome[Any]]]) -> None:
        for index, outcome in done:
            outcomes[index] = outcome
            if progress is not None:
                progress(outcome.name)

    if executor == "ray":
        _run_ray(fn, tagged, jobs, ray_address, chunk_size, collect)
    elif jobs == 1 or len(items) <= 1:
        for entry in tagged:
            collect(_run_chunk(fn, [entry]))
    else:
        _run_processes(fn, tagged, jobs, chunk_size, collect, start_method or default_start_method())
    return [o for o in outcomes if o is not None]


def default_start_method() -> str:
    """``fork`` on Linux when this process runs no other thread: the workers start at once with
    everything already imported and loaded (forking while threads hold locks is what deadlocks);
    else ``forkserver``: each worker starts from a clean server that imported motionref once."""
    import sys
    import threading

    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "forkserver"


def _run_processes(fn: Callable[[Any], Any], tagged: list[tuple[int, str, Any]], jobs: int,
                   chunk_size: int | None, collect: Callable[[list[tuple[int, Outcome[Any]]]], None],
                   start_method: str) -> None:
    context = multiprocessing.get_context(start_method)
    if start_method == "forkserver":
        target = getattr(fn, "func", fn)  # a functools.partial: its function's module
        context.set_forkserver_preload(sorted({"motionref", getattr(target, "__module__", "motionref")}))
    chunks = [list(c) for c in chunk_items(len(tagged), min(jobs, len(tagged)), chunk_size)]
    lost: list[int] = []
    token = id(tagged)  # unique while this batch runs (`tagged` lives until it returns)
    if start_method == "fork":
        _INHERITED[token] = tagged
    try:
        with ProcessPoolExecutor(max_workers=min(jobs, len(chunks)), mp_context=context,
                                 initializer=watch_parent, initargs=(os.getpid(),)) as pool:
            futures = {_submit(pool, fn, tagged, chunk): chunk for chunk in chunks}
            try:
                for future in as_completed(futures):
                    try:
                        collect(future.result())
                    except Exception:  # a worker died (killed, out of memory, crashed): the pool is broken
                        lost += futures[future]
            except BaseException:
                for future in futures:
                    future.cancel()
                raise
        if lost:
            _retry_alone(fn, tagged, sorted(lost), context, collect)
    finally:
        _INHERITED.pop(token, None)


def _submit(pool: ProcessPoolExecutor, fn: Callable[[Any], Any], tagged: list[tuple[int, str, Any]],
            chunk: list[int]) -> Any:
    """One chunk to the pool: its indexes when the workers are forked with the items
    (`_INHERITED`), else the items themselves."""
    if _INHERITED.get(id(tagged)) is tagged:
        return pool.submit(_run_inherited_chunk, fn, id(tagged), chunk)
    return pool.submit(_run_chunk, fn, [tagged[i] for i in chunk])


def _retry_alone(fn: Callable[[Any], Any], tagged: list[tuple[int, str, Any]], remaining: list[int],
                 context: Any, collect: Callable[[list[tuple[int, Outcome[Any]]]], None]) -> None:
    """Items lost with a broken pool, run again one after the other in a one-worker pool: the
    item whose worker dies is the one that killed it (an error outcome); the others are done."""
    failures_in_a_row = 0
    while remaining:
        with ProcessPoolExecutor(max_workers=1, mp_context=context, initializer=watch_parent,
                                 initargs=(os.getpid(),)) as pool:
            futures = [_submit(pool, fn, tagged, [i]) for i in remaining]
            for position, future in enumerate(futures):
                try:
                    collect(future.result())
                    failures_in_a_row = 0
                except Exception as exc:
                    why = f"worker failed ({type(exc).__name__}: {exc})".splitlines()[0]
                    failures_in_a_row += 1
                    # three items in a row kill their worker: the workers cannot run at all
                    failed = remaining[position:] if failures_in_a_row >= 3 else [remaining[position]]
                    collect([(i, Outcome(tagged[i][1], error=why)) for i in failed])
                    remaining = remaining[position + len(failed):]
                    break
            else:
                remaining = []


def _run_ray(fn: Callable[[Any], Any], tagged: list[tuple[int, str, Any]], jobs: int,
             address: str | None, chunk_size: int | None,
             collect: Callable[[list[tuple[int, Outcome[Any]]]], None]) -> None:
    try:
        import ray
    except ImportError as exc:
        raise ExecutorError("--executor ray needs Ray: pip install 'motionref[ray]'") from exc
    started = False
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"log_to_driver": False, "logging_level": "ERROR"}
        if address:
            kwargs["address"] = address
        else:
            kwargs["include_dashboard"] = False
            kwargs["num_cpus"] = jobs if jobs > 1 else None
        try:
            ray.init(**kwargs)
        except Exception as exc:  # connection refused, bad address...
            raise ExecutorError(f"cannot start Ray ({type(exc).__name__}: {exc})") from exc
        started = True
    try:
        remote = ray.remote(num_cpus=1)(_run_ray_chunk)
        cpus = max(1, int(ray.cluster_resources().get("CPU", jobs)))
        fn_ref = ray.put(fn)
        # a local Ray: its workers watch this process (on a cluster the driver's death ends the job)
        driver = None if address else os.getpid()
        chunk_of = {remote.remote(fn_ref, [tagged[i] for i in chunk], driver): chunk
                    for chunk in chunk_items(len(tagged), cpus, chunk_size)}
        pending = list(chunk_of)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    done = ray.get(ref)
                except Exception as exc:  # the worker or its node was lost
                    why = f"worker failed ({type(exc).__name__}: {exc})".splitlines()[0]
                    done = [(i, Outcome(tagged[i][1], error=why)) for i in chunk_of[ref]]
                collect(done)
    finally:
        if started:
            ray.shutdown()
