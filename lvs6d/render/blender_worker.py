"""The Blender worker process: ``python -m lvs6d.render.blender_worker FD TMP_DIR``.

Blender (``bpy``) lives only here, never in the lvs6d process: its memory grows over many
scenes in one process, so :class:`~lvs6d.render.blender_backend.BlenderRenderer` restarts this
process every K scenes, and a crash here (a segfault, the out-of-memory killer) cannot take the
run with it: the parent sees the process gone and raises a clear error.

Protocol: pickled tuples over the socket ``FD`` (a :class:`multiprocessing.connection.Connection`),
strictly one reply per request:

- ``("init", CyclesSettings)`` -> ``("ready", {"device", "blender", "pid"})``
- ``("build", ScenePayload)`` -> ``("built", cached mesh keys, seconds)``
- ``("render", [ViewRequest, ...], passes)`` -> ``("rendered", [ViewResult, ...])``
- ``("quit",)`` -> the process exits

Any reply carries ``rss_mb``, the process's resident memory after the request, as its last
element. An exception becomes ``("error", "Type: message", traceback text, rss_mb)``.
Blender's own console output goes to the process's stdout, a log file the parent reads back
into its error messages; the file is emptied when it passes :data:`MAX_LOG_BYTES`.
"""

from __future__ import annotations

import os
import sys
import time
import traceback

MAX_LOG_BYTES = 8 * 2**20   # the log (stdout, opened for appending) is emptied above this


def rss_mb() -> float:
    """Resident memory of this process (VmRSS), MB."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0   # peak, the fallback


def _trim_log() -> None:
    try:
        if os.fstat(1).st_size > MAX_LOG_BYTES:
            os.ftruncate(1, 0)
    except OSError:
        pass


def serve(conn, tmp_dir: str) -> bool:
    """Answer requests on ``conn`` until "quit" (returns False) or the parent goes away (True)."""
    scene = None
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return True
        kind = msg[0]
        if kind == "quit":
            return False
        try:
            if kind == "init":
                import bpy

                from lvs6d.render.blender_scene import build_blender_scene
                scene = build_blender_scene(msg[1], tmp_dir)
                reply = ("ready", {"device": scene.device, "blender": bpy.app.version_string,
                                   "pid": os.getpid()})
            elif kind == "build":
                t0 = time.perf_counter()
                keys = scene.build(msg[1])
                reply = ("built", keys, time.perf_counter() - t0)
            elif kind == "render":
                views, passes = msg[1], msg[2]
                reply = ("rendered", [scene.render(v, passes=passes) for v in views])
            else:
                raise ValueError(f"unknown request {kind!r}")
        except Exception as e:  # noqa: BLE001 - reported to the parent, which raises
            reply = ("error", f"{type(e).__name__}: {e}", traceback.format_exc())
        sys.stdout.flush()
        _trim_log()
        try:
            conn.send((*reply, rss_mb()))
        except OSError:
            return True


def main(argv: list[str]) -> int:
    import socket
    from multiprocessing.connection import Connection

    if len(argv) != 2:
        print("usage: python -m lvs6d.render.blender_worker FD TMP_DIR", file=sys.stderr)
        return 2
    sock = socket.socket(fileno=int(argv[0]))
    conn = Connection(sock.detach())
    try:
        orphaned = serve(conn, argv[1])
    finally:
        conn.close()
    if orphaned:    # nobody is left to remove the folder (EXR files, this log)
        import shutil
        shutil.rmtree(argv[1], ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
