"""Where scenes run: in this process, in a local process pool, or (later) as Ray tasks.

Every executor has one method, ``map_scenes(fn, indices, on_pair=None)``: it calls
``fn(i)`` for each scene index, somewhere, and yields ``(i, fn(i))`` as scenes finish (in
completion order, not index order). The scenes are independent and each one's bytes depend
only on (config, run seed, index), so where and in which order they run changes nothing in
the dataset.

``fn`` must be picklable (a module-level function or a ``functools.partial`` of one) for the
out-of-process executors. Per-pair progress: ``fn`` calls :func:`report_pair` after each
stereo pair; the executor forwards that to ``on_pair()`` in the parent.

A failing scene stops the run: the executor cancels the scenes not started, lets the running
ones finish (each is written whole or not at all, ``SceneWriter`` renames a complete
temporary folder), and raises :class:`SceneFailed` naming the scene.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue as queue_mod
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator, Protocol

EXECUTORS = ("local", "ray")

# Set in each pool worker by ``_init_worker``: where report_pair() sends its ticks.
_PAIR_QUEUE = None
# In-process executor: the parent's callback, called directly.
_PAIR_CALLBACK: Callable[[], None] | None = None


class SceneFailed(RuntimeError):
    """A scene raised; the message names the scene index and the original error."""


def report_pair() -> None:
    """Tell the parent one more stereo pair is done (no-op where nobody listens)."""
    if _PAIR_QUEUE is not None:
        _PAIR_QUEUE.put(1)
    elif _PAIR_CALLBACK is not None:
        _PAIR_CALLBACK()


def _init_worker(pair_queue) -> None:
    global _PAIR_QUEUE
    _PAIR_QUEUE = pair_queue


def _call_scene(fn: Callable[[int], Any], i: int) -> Any:
    """Run one scene, turning any error into a picklable one that names the scene."""
    try:
        return fn(i)
    except Exception as e:  # noqa: BLE001 - re-raised with the scene named
        raise SceneFailed(f"scene {i:06d}: {type(e).__name__}: {e}") from None


class Executor(Protocol):
    """The interface a render run needs from wherever scenes run."""

    workers: int

    def map_scenes(self, fn: Callable[[int], Any], indices: Iterable[int],
                   on_pair: Callable[[], None] | None = None) -> Iterator[tuple[int, Any]]:
        ...


class InlineExecutor:
    """Scenes one after another in this process (``--workers 1``; shares the parent's renderer)."""

    workers = 1

    def map_scenes(self, fn, indices, on_pair=None):
        global _PAIR_CALLBACK
        for i in indices:
            _PAIR_CALLBACK = on_pair
            try:
                yield i, _call_scene(fn, i)
            finally:
                _PAIR_CALLBACK = None


class LocalExecutor:
    """A pool of ``workers`` local processes, started with ``start_method``.

    "spawn" (default) or "forkserver": each worker is a fresh interpreter that builds its own
    OpenGL context; forking a process that already holds one is unsafe.
    """

    def __init__(self, *, workers: int, start_method: str = "spawn") -> None:
        if workers < 1:
            raise ValueError(f"--workers: must be at least 1, got {workers}")
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(f"start_method must be 'spawn' or 'forkserver', got {start_method!r}")
        self.workers = workers
        self.start_method = start_method

    def map_scenes(self, fn, indices, on_pair=None):
        ctx = mp.get_context(self.start_method)
        ticks = ctx.Queue()
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                   initializer=_init_worker, initargs=(ticks,))
        failed = None
        try:
            pending = {pool.submit(_call_scene, fn, i): i for i in indices}
            while pending:
                finished, _ = wait(pending, timeout=0.1, return_when=FIRST_COMPLETED)
                _drain(ticks, on_pair)
                for fut in finished:
                    i = pending.pop(fut)
                    if fut.cancelled():
                        continue
                    err = fut.exception()
                    if err is not None:
                        failed = failed or err
                        # Stop cleanly: drop scenes not started, let running ones finish whole.
                        for f in pending:
                            f.cancel()
                        continue
                    if failed is None:
                        yield i, fut.result()
            _drain(ticks, on_pair)
        finally:
            pool.shutdown(wait=True, cancel_futures=True)
            ticks.close()
        if failed is not None:
            if isinstance(failed, SceneFailed):
                raise SceneFailed(str(failed))
            # A worker that died (kill -9, out of memory) surfaces as BrokenProcessPool.
            raise SceneFailed(f"a worker process failed: {type(failed).__name__}: {failed}")


def _drain(ticks, on_pair) -> None:
    while True:
        try:
            ticks.get_nowait()
        except queue_mod.Empty:
            return
        if on_pair:
            on_pair()


class RayExecutor:
    """Scenes as Ray tasks on a local or existing cluster (the ``ray`` extra).

    Not implemented yet beyond the import check: ``ray`` is an optional, heavy dependency.
    """

    def __init__(self, *, workers: int, address: str | None = None) -> None:
        try:
            import ray  # noqa: F401
        except ModuleNotFoundError:
            raise RuntimeError("--executor ray needs Ray: pip install 'lvs6d[ray]' "
                               "(the 'ray' extra)") from None
        raise RuntimeError("--executor ray: the Ray executor is not implemented yet; "
                           "use --executor local, or --shard I/N on several machines")

    def map_scenes(self, fn, indices, on_pair=None):  # pragma: no cover - see __init__
        raise NotImplementedError


def default_workers() -> int:
    """One worker per core available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def build_executor(kind: str = "local", *, workers: int = 1, address: str | None = None,
                   start_method: str = "spawn") -> Executor:
    """The executor of ``--executor KIND --workers N [--address ADDR]``.

    ``local`` with one worker runs in this process (no pool, no second OpenGL context).
    """
    if kind not in EXECUTORS:
        raise ValueError(f"--executor: expected one of {EXECUTORS}, got {kind!r}")
    if kind == "ray":
        return RayExecutor(workers=workers, address=address)
    if address:
        raise ValueError("--address is for --executor ray")
    if workers == 1:
        return InlineExecutor()
    return LocalExecutor(workers=workers, start_method=start_method)
