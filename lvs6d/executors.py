"""Where scenes run: in this process, in a local process pool, or as Ray tasks.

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
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any, Callable, Iterable, Iterator, Protocol

from lvs6d.optional import optional_import

EXECUTORS = ("local", "ray")

# Set in each pool worker by ``_init_worker``: where report_pair() sends its ticks.
_PAIR_QUEUE = None
# In-process executor: the parent's callback, called directly.
_PAIR_CALLBACK: Callable[[], None] | None = None


_END = object()   # end of a lazy sequence of scene indices


class SceneFailed(RuntimeError):
    """A scene raised; the message names the scene index and the original error."""


def report_pair() -> None:
    """Tell the parent one more stereo pair is done (no-op where nobody listens)."""
    if _PAIR_QUEUE is not None:
        _PAIR_QUEUE.put(1)
    elif _PAIR_CALLBACK is not None:
        _PAIR_CALLBACK()


def _init_worker(pair_queue, core_groups=None) -> None:
    global _PAIR_QUEUE
    _PAIR_QUEUE = pair_queue
    if core_groups is not None:
        _pin_to(core_groups.get())


def _pin_to(cores: tuple[int, ...]) -> None:
    """Confine this process to ``cores``, with Mesa's llvmpipe and OpenMP using that many threads.

    Without it every worker's rasteriser starts one thread per core of the machine, and N
    workers on N cores fight over them (N^2 busy threads); pinned, the workers share nothing.
    Runs before a worker builds its OpenGL context, which is when llvmpipe reads LP_NUM_THREADS.
    """
    try:
        os.sched_setaffinity(0, set(cores))
    except (AttributeError, OSError):  # not Linux, or the cores went away
        return
    for var in ("LP_NUM_THREADS", "OMP_NUM_THREADS"):
        os.environ[var] = str(len(cores))


def core_groups(workers: int, cores: list[int] | None = None) -> list[tuple[int, ...]] | None:
    """Split this process's cores into ``workers`` disjoint groups (sizes differ by at most one);
    ``None`` when there are fewer cores than workers (pinning would then only get in the way)."""
    cores = sorted(os.sched_getaffinity(0)) if cores is None else sorted(cores)
    if workers > len(cores):
        return None
    q, r = divmod(len(cores), workers)
    out, at = [], 0
    for k in range(workers):
        n = q + (k < r)
        out.append(tuple(cores[at:at + n]))
        at += n
    return out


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

    ``pin_cores`` (default): when there are at least as many cores as workers, each worker is
    confined to its own share of them (:func:`core_groups`, :func:`_pin_to`). ``cores`` limits
    the pool to those cores (default: every core this process may use).
    """

    def __init__(self, *, workers: int, start_method: str = "spawn", pin_cores: bool = True,
                 cores: list[int] | None = None) -> None:
        if workers < 1:
            raise ValueError(f"--workers: must be at least 1, got {workers}")
        if start_method not in ("spawn", "forkserver"):
            raise ValueError(f"start_method must be 'spawn' or 'forkserver', got {start_method!r}")
        self.workers = workers
        self.start_method = start_method
        self.pin_cores = pin_cores
        self.cores = None if cores is None else sorted(set(cores))

    def map_scenes(self, fn, indices, on_pair=None):
        ctx = mp.get_context(self.start_method)
        # A SimpleQueue writes each tick to its pipe inside report_pair(), before the scene's
        # result goes back; a Queue's feeder thread could still hold the last ticks then.
        ticks = ctx.SimpleQueue()
        groups = core_groups(self.workers, self.cores) if self.pin_cores else None
        slots = None
        if groups is not None:
            slots = ctx.Queue()  # each worker takes one group as it starts
            for g in groups:
                slots.put(g)
        pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx,
                                   initializer=_init_worker, initargs=(ticks, slots))
        failed = None
        # Scenes are handed to the pool a few at a time: ``indices`` may be a lazy run of
        # 10^9 scenes, and one future per scene up front would not fit in memory.
        todo, window, pending = iter(indices), 2 * self.workers, {}
        try:
            while True:
                while failed is None and len(pending) < window:
                    i = next(todo, _END)
                    if i is _END:
                        break
                    pending[pool.submit(_call_scene, fn, i)] = i
                if not pending:
                    break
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
            if slots is not None:
                slots.close()
        if failed is not None:
            if isinstance(failed, SceneFailed):
                raise SceneFailed(str(failed))
            # A worker that died (kill -9, out of memory) surfaces as BrokenProcessPool.
            raise SceneFailed(f"a worker process failed: {type(failed).__name__}: {failed}")


def _drain(ticks, on_pair) -> None:
    while not ticks.empty():
        ticks.get()
        if on_pair:
            on_pair()


class RayExecutor:
    """Scenes as Ray tasks, on a local Ray instance or an existing cluster (the ``ray`` extra).

    ``address=None`` joins the cluster named by ``RAY_ADDRESS`` when that is set, and otherwise
    starts a local instance with ``workers`` CPUs (one per core by default); ``"auto"`` or
    ``"HOST:PORT"`` (or ``"ray://HOST:10001"`` through Ray Client) joins a running cluster. Every
    node must have lvs6d installed and see the output folder at the same path (a shared file
    system).

    At most ``workers`` scenes are in flight (one Ray task each, 1 CPU each); ``workers=None``
    means one per CPU of the cluster. A task whose worker process or node dies is retried up to
    ``max_retries`` times; an exception inside a scene is not retried (it would fail the same
    way: a scene is a pure function of its index) and stops the run like the local executor
    does. A retried scene may run twice at once; each attempt writes its own temporary folder
    and the rename into place decides which one lands (:class:`~lvs6d.dataset.writer.SceneWriter`).
    """

    def __init__(self, *, workers: int | None = None, address: str | None = None,
                 max_retries: int = 3) -> None:
        _import_ray()
        if workers is not None and workers < 1:
            raise ValueError(f"--workers: must be at least 1, got {workers}")
        if max_retries < 0:
            raise ValueError(f"max_retries: must be 0 or more, got {max_retries}")
        self.workers = workers
        self.address = address
        self.max_retries = max_retries

    def _connect(self):
        ray = _import_ray()
        if not ray.is_initialized():
            # Each task holds 1 CPU: its rasteriser gets one thread (see _pin_to).
            kwargs = dict(include_dashboard=False, log_to_driver=True, logging_level="WARNING",
                          runtime_env={"env_vars": {"LP_NUM_THREADS": "1"}})
            if self.address is None and not os.environ.get("RAY_ADDRESS"):
                kwargs["num_cpus"] = self.workers or default_workers()
            try:
                ray.init(address=self.address, **kwargs)
            except ConnectionError as e:
                raise RuntimeError(f"--address {self.address}: cannot join the Ray cluster ({e})") from None
        return ray

    def map_scenes(self, fn, indices, on_pair=None):
        ray = self._connect()
        in_flight = self.workers or max(1, int(ray.cluster_resources().get("CPU", 1)))
        counter = ray.remote(_PairCounter).options(num_cpus=0).remote() if on_pair else None
        task = ray.remote(num_cpus=1)(_ray_scene).options(max_retries=self.max_retries,
                                                         retry_exceptions=False)
        fn_ref = ray.put(fn)  # serialised once, not once per scene
        todo = iter(indices)   # lazy: a run may hold 10^9 scenes
        nxt = next(todo, _END)
        running: dict = {}
        failed: str | None = None
        try:
            while running or (nxt is not _END and failed is None):
                while nxt is not _END and failed is None and len(running) < in_flight:
                    running[task.remote(fn_ref, nxt, counter)] = nxt
                    nxt = next(todo, _END)
                ready, _ = ray.wait(list(running), num_returns=1, timeout=0.2)
                _drain_counter(ray, counter, on_pair)
                for ref in ready:
                    i = running.pop(ref)
                    try:
                        result = ray.get(ref)
                    except Exception as e:  # noqa: BLE001 - a scene error, or retries used up
                        failed = failed or _ray_failure_message(e, i)
                        continue  # let the running scenes finish whole, start no more
                    if failed is None:
                        yield i, result
            _drain_counter(ray, counter, on_pair)
        finally:
            for ref in running:  # the caller stopped early (an error, Ctrl-C): stop the rest
                ray.cancel(ref, force=True)
            if counter is not None:
                ray.kill(counter)
        if failed is not None:
            raise SceneFailed(failed)


def _import_ray():
    return optional_import("ray", purpose="--executor ray", package="Ray", extra="ray", pip="ray")


def _ray_scene(fn, i: int, counter) -> Any:
    """The body of one Ray task: run scene ``i``, forwarding report_pair() to ``counter``."""
    global _PAIR_CALLBACK
    sent: list = []   # the ticks' ObjectRefs: waited for before the result goes back
    _PAIR_CALLBACK = (lambda: sent.append(counter.add.remote())) if counter is not None else None
    try:
        result = _call_scene(fn, i)
    finally:
        _PAIR_CALLBACK = None
    if sent:
        # The driver's take() is another caller's call, unordered with ours: without this wait
        # the last ticks could still be queued at the actor when the driver's final take runs.
        import ray
        ray.get(sent)
    return result


class _PairCounter:
    """Counts report_pair() ticks from every task; the driver takes them every 0.2 s."""

    def __init__(self) -> None:
        self.n = 0

    def add(self) -> None:
        self.n += 1

    def take(self) -> int:
        n, self.n = self.n, 0
        return n


def _drain_counter(ray, counter, on_pair) -> None:
    if counter is None:
        return
    for _ in range(ray.get(counter.take.remote())):
        on_pair()


def _ray_failure_message(e: Exception, i: int) -> str:
    """What to tell the user about a failed Ray task (the scene's own error when there is one)."""
    cause = getattr(e, "cause", None)
    if isinstance(cause, SceneFailed):
        return str(cause)
    name = type(e).__name__
    if "WorkerCrashed" in name or "NodeDied" in name or "ActorDied" in name or "ObjectLost" in name:
        return f"scene {i:06d}: its Ray worker died and the retries ran out ({name}: {e})"
    return f"scene {i:06d}: {name}: {e}"


def default_workers() -> int:
    """One worker per core available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def build_executor(kind: str = "local", *, workers: int | None = 1, address: str | None = None,
                   start_method: str = "spawn", max_retries: int = 3) -> Executor:
    """The executor of ``--executor KIND --workers N [--address ADDR]``.

    ``local`` with one worker runs in this process (no pool, no second OpenGL context).
    """
    if kind not in EXECUTORS:
        raise ValueError(f"--executor: expected one of {EXECUTORS}, got {kind!r}")
    if kind == "ray":
        return RayExecutor(workers=workers, address=address, max_retries=max_retries)
    if address:
        raise ValueError("--address is for --executor ray")
    if workers == 1:
        return InlineExecutor()
    return LocalExecutor(workers=workers, start_method=start_method)
