"""The lvs6d side of the Blender worker process: start it, talk to it, notice when it dies.

:class:`WorkerProcess` starts ``python -m lvs6d.render.blender_worker`` with one end of a
socket pair, the same interpreter and ``sys.path`` as this process, and its stdout / stderr in
a log file. Every wait for a reply polls the socket and the process together, so a worker
that crashes (segfault, out-of-memory kill) gives :class:`BlenderWorkerError` with its exit
status and the end of its log within a second, and one that stops answering is killed after
``timeout_s``. Nothing here imports bpy.
"""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import weakref
from multiprocessing.connection import Connection

LOG_TAIL_LINES = 25     # lines of the worker's log quoted in an error
POLL_S = 0.25           # how often a wait checks that the worker is still alive


class BlenderWorkerError(RuntimeError):
    """The Blender worker failed: it raised, crashed, or stopped answering."""


def _scratch_root() -> str:
    """Where the worker's EXR files go: RAM (/dev/shm) when it is there."""
    shm = "/dev/shm"
    return shm if os.path.isdir(shm) and os.access(shm, os.W_OK) else tempfile.gettempdir()


def _stop(proc: subprocess.Popen, conn: Connection, tmp_dir: str, grace_s: float = 10.0) -> None:
    """Ask the worker to quit, kill it if it does not, remove its folder (also at exit / GC)."""
    try:
        if proc.poll() is None:
            try:
                conn.send(("quit",))
            except OSError:
                pass
            try:
                proc.wait(timeout=grace_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
    finally:
        conn.close()
        shutil.rmtree(tmp_dir, ignore_errors=True)


class WorkerProcess:
    """One running Blender worker.

    Parameters
    ----------
    startup_timeout_s : float
        Longest wait for bpy to import and the render device to be set up.
    """

    def __init__(self, settings, *, startup_timeout_s: float = 300.0):
        self.tmp_dir = tempfile.mkdtemp(prefix="lvs6d-blender-", dir=_scratch_root())
        self.log_path = os.path.join(self.tmp_dir, "worker.log")
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        # The same modules as this process (lvs6d from a checkout, bpy from a --target folder).
        env["PYTHONPATH"] = os.pathsep.join(p for p in sys.path if p)
        env.setdefault("PYTHONUNBUFFERED", "1")
        with open(self.log_path, "ab") as log:
            self.proc = subprocess.Popen(
                [sys.executable, "-m", "lvs6d.render.blender_worker", str(theirs.fileno()), self.tmp_dir],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL, stdout=log,
                stderr=subprocess.STDOUT, env=env, close_fds=True)
        theirs.close()
        self.conn = Connection(ours.detach())
        self._finalizer = weakref.finalize(self, _stop, self.proc, self.conn, self.tmp_dir)
        self.pid = self.proc.pid
        self.rss_mb = 0.0
        try:
            self.info = self.request(("init", settings), "starting (importing bpy, choosing the device)",
                                     startup_timeout_s)[0]
        except BaseException:
            self.close()
            raise

    # -- errors -------------------------------------------------------------------------------

    def log_tail(self, n: int = LOG_TAIL_LINES) -> str:
        try:
            with open(self.log_path, "rb") as f:
                f.seek(max(0, os.path.getsize(self.log_path) - 64 * 1024))
                lines = f.read().decode("utf-8", "replace").splitlines()
        except OSError:
            return "(no log)"
        return "\n".join(lines[-n:]) or "(empty log)"

    def _died(self, doing: str) -> BlenderWorkerError:
        try:
            rc = self.proc.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            rc = None
        if rc is None:
            how = "closed its connection"
        elif rc < 0:
            name = signal.Signals(-rc).name if -rc in signal.Signals._value2member_map_ else str(-rc)
            how = f"was killed by signal {name}" + (" (out of memory?)" if -rc == signal.SIGKILL else "")
        else:
            how = f"exited with status {rc}"
        tail, kept = self.log_tail(), self._keep_log()
        self.close()
        return BlenderWorkerError(f"the Blender worker (pid {self.pid}) {how} while {doing}. "
                                  f"Last lines of its log (kept as {kept}):\n{tail}")

    def _keep_log(self) -> str:
        """Copy the log out of the worker's folder (removed on close); returns where to."""
        kept = os.path.join(tempfile.gettempdir(), f"lvs6d-blender-worker-{self.pid}.log")
        try:
            shutil.copyfile(self.log_path, kept)
        except OSError:
            return "(not kept)"
        return kept

    # -- requests -----------------------------------------------------------------------------

    def request(self, msg: tuple, doing: str, timeout_s: float) -> tuple:
        """Send ``msg``, wait for the reply; returns its fields without the kind and rss."""
        if not self.alive:
            raise BlenderWorkerError(f"the Blender worker (pid {self.pid}) is not running")
        try:
            self.conn.send(msg)
        except OSError:
            raise self._died(doing) from None
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                ready = self.conn.poll(POLL_S)
            except OSError:
                raise self._died(doing) from None
            if ready:
                try:
                    reply = self.conn.recv()
                except (EOFError, OSError):
                    raise self._died(doing) from None
                break
            if self.proc.poll() is not None:
                raise self._died(doing)
            if time.monotonic() > deadline:
                self.proc.kill()
                tail, kept = self.log_tail(), self._keep_log()
                self.close()
                raise BlenderWorkerError(
                    f"the Blender worker (pid {self.pid}) gave no answer in {timeout_s:.0f} s while "
                    f"{doing}; it was killed (raise render.blender.timeout_s for slower renders). "
                    f"Last lines of its log (kept as {kept}):\n{tail}")
        self.rss_mb = float(reply[-1])
        if reply[0] == "error":
            raise BlenderWorkerError(f"the Blender worker failed while {doing}: {reply[1]}\n{reply[2]}")
        return reply[1:-1]

    @property
    def alive(self) -> bool:
        return self._finalizer.alive and self.proc.poll() is None

    def close(self) -> None:
        """Stop the worker (politely, then by force) and remove its folder."""
        self._finalizer()


def build_worker_process(settings, *, startup_timeout_s: float = 300.0) -> WorkerProcess:
    """A started :class:`WorkerProcess` for ``CyclesSettings`` ``settings``."""
    return WorkerProcess(settings, startup_timeout_s=startup_timeout_s)
