"""Process-tree helpers for the soak and fault benchmarks (Linux /proc, no extra dependency)."""

from __future__ import annotations

import os
from pathlib import Path


def children(pid: int, recursive: bool = True) -> list[int]:
    """PIDs of the children (and, with ``recursive``, all descendants) of ``pid``."""
    kids: dict[int, list[int]] = {}
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
        except OSError:
            continue
        # "pid (comm) state ppid ...": comm may hold spaces and parentheses, so split after the last ')'.
        ppid = int(stat[stat.rindex(")") + 2:].split()[1])
        kids.setdefault(ppid, []).append(int(d.name))
    out, todo = [], list(kids.get(pid, []))
    while todo:
        p = todo.pop()
        out.append(p)
        if recursive:
            todo.extend(kids.get(p, []))
    return sorted(out)


def cmdline(pid: int) -> str:
    """The command line of ``pid`` (empty when it has gone); Ray workers show ``ray::TASK``."""
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace").strip()
    except OSError:
        return ""


def rss_bytes(pid: int) -> int:
    """Resident set size of ``pid`` in bytes (0 when it has gone)."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return 0


def tree_rss_bytes(pid: int | None = None) -> int:
    """Resident set size of ``pid`` (default: this process) plus all its descendants, bytes."""
    pid = os.getpid() if pid is None else pid
    return rss_bytes(pid) + sum(rss_bytes(c) for c in children(pid))
