"""Machine description written into every benchmark's results; the commit of a tree, and a
tree checked out at a revision for benchmarks that compare one against another."""

import os
import platform
import subprocess
from pathlib import Path


def machine() -> dict:
    """CPU model, cores, Python and platform."""
    cpu = platform.processor()
    try:
        with open("/proc/cpuinfo") as fh:
            cpu = next(line.split(":", 1)[1].strip() for line in fh if "model name" in line)
    except (OSError, StopIteration):
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version(),
            "platform": platform.platform()}


def commit(tree: Path) -> str | None:
    """The short hash of the commit checked out in ``tree`` (None outside git)."""
    out = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"],
                         capture_output=True, text=True)
    return out.stdout.strip() or None


def checkout(root: Path, rev: str, tmp: Path) -> tuple[Path, str]:
    """The directory to import t1taichi from for ``rev`` of the repository at ``root``, and
    its short commit: ``root`` itself for ``"."`` (``+changes`` when t1taichi/ has
    uncommitted changes), else a detached git worktree under ``tmp`` (``git worktree prune``
    after deleting ``tmp`` removes it from the repository's list)."""
    if rev == ".":
        head = commit(root) or "?"
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "t1taichi"],
                               capture_output=True, text=True).stdout.strip()
        return root, head + ("+changes" if dirty else "")
    path = tmp / f"tree_{rev}"
    subprocess.run(["git", "-C", str(root), "worktree", "add", "--detach", "-f", str(path),
                    rev], check=True, capture_output=True)
    return path, commit(path) or rev
