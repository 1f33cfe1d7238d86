"""Run as ``python -m t1taichi.render._probe``: exit 0 if offscreen GGUI draws correctly.

Run in a child process by :func:`t1taichi.render.movie.probe_vulkan`, so that a missing or
broken Vulkan driver (which can abort the process rather than raise) cannot take the
caller down.  It draws one full-window triangle and checks the colour read back.
"""

import sys


def main():
    try:
        import numpy as np
        import taichi as ti

        ti.init(arch=ti.cpu, log_level=ti.WARN)
        window = ti.ui.Window("probe", (16, 16), show_window=False, vsync=False)
        canvas = window.get_canvas()
        tri = ti.Vector.field(2, ti.f32, 3)
        tri.from_numpy(np.array([[-1.0, -1.0], [3.0, -1.0], [-1.0, 3.0]], np.float32))
        canvas.set_background_color((1.0, 1.0, 1.0))
        canvas.triangles(tri, color=(1.0, 0.0, 0.0))
        img = window.get_image_buffer_as_numpy()
        window.destroy()
    except Exception as err:  # any failure means "no offscreen rendering", with its reason
        print(f"{type(err).__name__}: {err}".splitlines()[0])
        return 1
    if img.shape != (16, 16, 4) or not np.allclose(img[8, 8, :3], (1.0, 0.0, 0.0), atol=0.02):
        print(f"offscreen GGUI drew the wrong picture (centre pixel {img[8, 8, :3]})")
        return 1
    print("ok")
    return 0


if __name__ == "__main__":
    sys.exit(main())
