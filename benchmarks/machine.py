"""Machine description written into every benchmark's results, and the commit of a tree."""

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
