"""``t1taichi render traj.h5 -o movie.mp4|frames/``: movies, PNG frames, ParaView files."""

from pathlib import Path

from t1taichi.errors import InputError


def add_parser(sub):
    p = sub.add_parser("render", help="render a trajectory to MP4 / PNG frames / ParaView",
                       description="Render an HDF5 trajectory offscreen (Taichi raster kernels "
                       "on the CPU, GGUI through Vulkan on a GPU, or matplotlib).")
    p.add_argument("trajectory", help="HDF5 trajectory written by 't1taichi run'")
    p.add_argument("-o", "--output", help="movie (.mp4) or directory for PNG frames")
    p.add_argument("--color", choices=("myosin", "tension"), default="myosin",
                   help="junction colouring (default: myosin)")
    p.add_argument("--fill", choices=("type", "myosin"), default="type",
                   help="cell fill: by type or by activated myosin m_act (default: type)")
    p.add_argument("--size", type=int, default=1024, help="frame size in pixels (square)")
    p.add_argument("--fps", type=int, default=10)
    p.add_argument("--backend", choices=("auto", "raster", "ggui", "mpl"), default="auto",
                   help="auto: GGUI when Taichi runs on a GPU and Vulkan works, else raster")
    p.add_argument("--every", type=int, default=1, help="use every N-th recorded frame")
    p.add_argument("--vtk", metavar="DIR", help="also write ParaView VTP files and .pvd series")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    from t1taichi.io import open_trajectory

    if not args.output and not args.vtk:
        raise InputError("nothing to do: give -o movie.mp4 (or a directory) and/or --vtk DIR")
    if args.every < 1:
        raise InputError(f"--every {args.every}: expected an integer >= 1")
    written = []
    with open_trajectory(args.trajectory) as traj:
        frames = _Every(traj, args.every)
        if len(frames) == 0:
            raise InputError(f"{args.trajectory}: the trajectory has no complete frame")
        if args.output:
            from t1taichi.render.movie import render_frames

            render_frames(frames, args.output, color=args.color, fill=args.fill,
                          size=(args.size, args.size), fps=args.fps, backend=args.backend,
                          progress=not args.quiet)
            written.append(str(args.output))
        if args.vtk:
            from t1taichi.io.vtk import write_pvd

            write_pvd(frames, args.vtk, stem=Path(args.trajectory).stem)
            written.append(str(args.vtk))
    print(f"rendered {len(frames)} frames: {', '.join(written)}")
    return 0


class _Every:
    """Every n-th frame of a trajectory, read lazily (re-iterable)."""

    def __init__(self, traj, n):
        self.traj, self.picks = traj, range(0, len(traj), n)

    def __len__(self):
        return len(self.picks)

    def __getitem__(self, i):
        return self.traj[self.picks[i]]

    def __iter__(self):
        return (self.traj[i] for i in self.picks)
