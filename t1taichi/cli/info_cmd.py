"""``t1taichi info``: versions, Taichi backends, whether offscreen rendering works."""

import json
import platform
import sys


def add_parser(sub):
    p = sub.add_parser("info", help="versions, Taichi archs, offscreen rendering check")
    p.add_argument("--json", action="store_true", help="machine-readable output")
    p.set_defaults(func=run)


def gather() -> dict:
    """The facts ``t1taichi info`` reports (no Taichi runtime is initialised here)."""
    import h5py
    import numpy
    import scipy
    import taichi

    from t1taichi import __version__
    from t1taichi.engine.runtime import available_archs
    from t1taichi.render.movie import probe_vulkan

    probe = probe_vulkan()
    return {
        "t1taichi": __version__,
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "taichi": ".".join(map(str, taichi.__version__)),
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "h5py": h5py.__version__,
        "taichi_archs": available_archs(),
        "offscreen_rendering": probe.available,
        "offscreen_rendering_detail": probe.detail,
    }


def run(args) -> int:
    facts = gather()
    if args.json:
        print(json.dumps(facts, indent=2))
        return 0
    width = max(len(k) for k in facts)
    for key, value in facts.items():
        if isinstance(value, list):
            value = ", ".join(value) or "none"
        elif isinstance(value, bool):
            value = "yes" if value else "no"
        print(f"{key.replace('_', ' '):<{width}}  {value}")
    return 0
