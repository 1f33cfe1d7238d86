"""``t1taichi run SCENE``: run a scene's protocol, record HDF5, optionally render a movie."""

import contextlib
import json
from pathlib import Path

_SHORTCUTS = {  # option -> dotted scene key
    "beta": "model.beta", "f_pull": "model.f_pull", "tau_v": "model.tau_v",
    "tau_m": "model.tau_m", "noise": "model.noise", "seed": "run.seed", "dt": "protocol.dt",
    "dt_min": "protocol.dt_min",
    "t_pull": "protocol.t_pull", "t_active": "protocol.t_active", "arch": "run.arch",
    "engine": "run.engine", "every": "record.every",
}


def add_parser(sub):
    p = sub.add_parser("run", help="run a scene (built-in name or TOML file) to HDF5",
                       description="Run the two-phase protocol of a scene (SPEC §4) and record "
                       "its trajectory. Built-in scenes: hex, random.")
    p.add_argument("scene", help="built-in scene name (hex, random) or a .toml scene file")
    p.add_argument("-o", "--output", help="HDF5 trajectory to write (default: the scene's "
                   "[record] path, else out/<scene>.h5)")
    p.add_argument("--beta", type=float, help="activity of active cells (f*)")
    p.add_argument("--f-pull", type=float, help="pulling force per boundary vertex (f*)")
    p.add_argument("--tau-v", type=float, help="viscoelastic time (t*)")
    p.add_argument("--tau-m", type=float, help="myosin time (t*)")
    p.add_argument("--noise", type=float, help="myosin noise strength f (0: off)")
    p.add_argument("--seed", type=int, help="noise seed")
    p.add_argument("--dt", type=float, help="time step of the active phase (t*)")
    p.add_argument("--dt-min", type=float, help="adaptive steps: the smallest, dt / 2**k "
                   "(each step takes dt, dt/2, ..., dt_min by the stability limits of the "
                   "state; docs/STABILITY.md)")
    p.add_argument("--t-pull", type=float, help="duration of the pulling phase (t*)")
    p.add_argument("--t-active", type=float, help="duration of the active phase (t*)")
    p.add_argument("--arch", choices=("auto", "cpu", "gpu"))
    p.add_argument("--engine", choices=("auto", "serial", "parallel"))
    p.add_argument("--every", type=int, help="steps between recorded frames")
    p.add_argument("--set", action="append", default=[], metavar="SECTION.KEY=VALUE",
                   help="override any scene value, e.g. --set model.alpha=0.2 (repeatable)")
    p.add_argument("--movie", help="also render a movie (.mp4) or PNG frames (directory)")
    p.add_argument("--summary", metavar="PNG", help="also write a one-page summary figure")
    p.add_argument("--resume", metavar="OUT.H5", help="continue an interrupted run from its "
                   "last complete frame (same scene and options)")
    p.add_argument("--json", action="store_true", help="print a machine-readable summary")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def _overrides(args) -> dict:
    from t1taichi.scenes import parse_set

    out = parse_set(args.set)
    for name, key in _SHORTCUTS.items():
        value = getattr(args, name)
        if value is not None:
            out[key] = value
    return out


def run(args) -> int:
    from t1taichi.io import open_trajectory
    from t1taichi.runs import NotResumable, run_summary, run_to_file
    from t1taichi.scenes import load_scene

    scene = load_scene(args.scene, overrides=_overrides(args))
    out = Path(args.resume or args.output or scene.record.path or f"out/{scene.name}.h5")
    outputs = {"trajectory": str(out)}
    movie = args.movie or scene.render.movie
    with contextlib.ExitStack() as stack:
        if movie:
            # started now: it starts up and draws the movie while the run steps, and draws
            # the rest after the run while the summary figure is made
            from t1taichi.render.job import MovieProcess

            r = scene.render
            movie_job = stack.enter_context(MovieProcess(
                movie, color=r.color, fill=r.fill, size=r.size, fps=r.fps, backend=r.backend,
                arch=scene.options.arch, progress=not args.quiet, follow=out))
        try:
            sim = run_to_file(scene, out, resume=bool(args.resume), progress=not args.quiet)
        except NotResumable as err:
            raise NotResumable(f"--resume {err}") from None
        if movie:
            movie_job.render(out)
            outputs["movie"] = str(movie_job.out)
        if args.summary:
            from t1taichi.plots.run_figs import summary_figure

            Path(args.summary).parent.mkdir(parents=True, exist_ok=True)
            with open_trajectory(out) as traj:
                summary_figure(traj, args.summary, central=sim.central_pair(scene.tissue),
                               t_pull=scene.protocol.t_pull)
            outputs["summary"] = str(args.summary)
        if movie:
            movie_job.wait()
    summary = run_summary(sim, scene, outputs=outputs)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        t1 = summary["first_t1_time"]
        print(f"{scene.name}: {summary['steps']} steps in {summary['wall_time_s']:.1f} s; "
              f"{summary['n_t1']} T1 transitions"
              + (f", first {t1:.1f} t* after activation" if t1 is not None else "")
              + f"; wrote {', '.join(outputs.values())}")
    return 0
