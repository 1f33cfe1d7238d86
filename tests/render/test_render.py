"""Rendering: pixel colours of hand-built honeycomb frames on every backend, layout, movies,
backend choice."""

import numpy as np
import pytest

from t1taichi.errors import InputError
from t1taichi.render import FrameRenderer, colors, movie, render_frames, vulkan_available
from t1taichi.render.drawing import Layout, movie_bounds, union_bounds
from t1taichi.render.encode import rgb_to_yuv420
from t1taichi.render.movie import VulkanProbe

SIDE = float(np.sqrt(2.0 / (3.0 * np.sqrt(3.0))))  # unit-area hexagon
SIZE = (520, 440)  # not square, so that a transposed picture fails the checks


def honeycomb(nx, ny):
    """A frame of nx × ny flat-topped hexagons, and the hexagon centres.

    Cell c has type c % 3 and myosin v_c = (c % 7) / 6 on each of its sides, so its m_act is
    6 v_c; a boundary junction has 0 on its outside side.
    """
    index, x, cells, centres = {}, [], [], []
    for i in range(nx):
        for j in range(ny):
            cx, cy = 1.5 * SIDE * i, np.sqrt(3.0) * SIDE * (j + 0.5 * (i % 2))
            centres.append((cx, cy))
            ids = []
            for k in range(6):
                p = (cx + SIDE * np.cos(np.pi * k / 3), cy + SIDE * np.sin(np.pi * k / 3))
                key = (round(p[0], 6), round(p[1], 6))
                if key not in index:
                    index[key] = len(x)
                    x.append(p)
                ids.append(index[key])
            cells.append(ids)
    edges = {}  # (lo, hi) -> [a, b, cell traversing a->b, other cell]
    for c, ids in enumerate(cells):
        for k in range(6):
            a, b = ids[k], ids[(k + 1) % 6]
            e = edges.setdefault((min(a, b), max(a, b)), [a, b, -1, -1])
            e[2 if (a, b) == (e[0], e[1]) else 3] = c
    ev = np.array([e[:2] for e in edges.values()], np.int32)
    ec = np.array([e[2:] for e in edges.values()], np.int32)
    n_cells, n_vertices = len(cells), len(x)
    value = (np.arange(n_cells) % 7) / 6.0
    myosin = np.where(ec >= 0, value[np.maximum(ec, 0)], 0.0)
    frame = dict(x=np.array(x), f_ext=np.zeros((n_vertices, 2)),
                 vertex_pull=np.zeros(n_vertices, np.int8),
                 cell_offsets=np.arange(0, 6 * n_cells + 1, 6, dtype=np.int64),
                 cell_vertices=np.array(cells, np.int32).ravel(),
                 cell_type=(np.arange(n_cells) % 3).astype(np.int8),
                 edge_vertices=ev, edge_cells=ec, l0=np.full(len(ev), SIDE), myosin=myosin,
                 tension=np.linspace(-0.2, 0.8, len(ev)), t=1.25, step=125, phase=1)
    return frame, np.array(centres)


def pull_right_edge(frame, force=0.1):
    x = frame["x"]
    right = x[:, 0] > x[:, 0].max() - 1e-6
    frame["vertex_pull"][right] = 1
    frame["f_ext"][right] = (force, 0.0)
    return right


@pytest.fixture(params=["raster", "ggui", "mpl"])
def backend(request):
    if request.param == "ggui" and not vulkan_available():
        pytest.skip(f"offscreen Vulkan unavailable: {movie.probe_vulkan().detail}")
    return request.param


def panel_mask(layout):
    """True on the panel box of a layout."""
    mask = np.zeros((layout.height, layout.width), bool)
    x0, y0, w, h = layout.panel_box
    mask[y0:y0 + h, x0:x0 + w] = True
    return mask


def colours_at(image, pixels):
    """Colours of an image at pixel coordinates (x right, y down)."""
    ij = np.floor(pixels).astype(int)
    return image[ij[:, 1], ij[:, 0]].astype(float) / 255.0


def test_cells_filled_by_type(backend):
    frame, centres = honeycomb(7, 6)
    pull_right_edge(frame)
    with FrameRenderer(SIZE, fill="type", backend=backend) as r:
        image = r.render(frame)
        px = r.layout(frame).to_pixels(centres)
    assert r.backend == backend
    assert image.shape == (SIZE[1], SIZE[0], 3) and image.dtype == np.uint8
    expected = colors.TYPE_COLORS[frame["cell_type"]]
    np.testing.assert_allclose(colours_at(image, px), expected, atol=2.5 / 255)


def test_cells_filled_by_m_act(backend):
    frame, centres = honeycomb(7, 6)
    m_act = 6.0 * (np.arange(len(centres)) % 7) / 6.0
    with FrameRenderer(SIZE, fill="myosin", color="tension", backend=backend) as r:
        image = r.render(frame)
        px = r.layout(frame).to_pixels(centres)
    np.testing.assert_allclose(colours_at(image, px), colors.M_ACT.rgb(m_act), atol=2.5 / 255)


def test_junctions_coloured_by_myosin_mean(backend):
    frame, _ = honeycomb(7, 6)
    ev, ec = frame["edge_vertices"], frame["edge_cells"]
    inner = (ec >= 0).all(axis=1)
    value = (np.arange(len(frame["cell_type"])) % 7) / 6.0
    expected = 0.5 * (value[ec[inner, 0]] + value[ec[inner, 1]])
    with FrameRenderer(SIZE, color="myosin", backend=backend) as r:
        image = r.render(frame)
        mid = r.layout(frame).to_pixels(frame["x"][ev[inner]].mean(axis=1))
    got = colours_at(image, mid)
    err = np.abs(got - colors.MYOSIN.rgb(expected)).max(axis=1)
    assert np.mean(err < 12 / 255) > 0.95, f"junction colours off: max error {err.max():.3f}"


def test_arrows_and_panel_are_drawn(backend):
    frame, _ = honeycomb(7, 6)
    right = pull_right_edge(frame, force=0.2)
    with FrameRenderer(SIZE, backend=backend) as r:
        image = r.render(frame)
        later = r.render(dict(frame, t=99.5))
        layout = r.layout(frame)
        base = layout.to_pixels(frame["x"][right])
    # a point along each arrow shaft, a quarter of the way out, is black
    shaft = base + np.array([0.25 * 0.2 * colors.ARROW_LENGTH_PER_FORCE * layout.scale, 0.0])
    assert (colours_at(image, shaft) < 0.15).all()
    x0, y0, x1, y1 = r._panel(layout).box
    panel = (slice(y0, y1), slice(x0, x1))
    assert (image[panel] < 128).any()  # text and colour bar
    # the time label changes with t; the rest of the picture does not
    assert not np.array_equal(later[panel], image[panel])
    outside = np.ones(image.shape[:2], bool)
    outside[panel] = False
    np.testing.assert_array_equal(later[outside], image[outside])


def test_buffers_follow_changing_counts(backend):
    big, big_centres = honeycomb(7, 6)
    small, small_centres = honeycomb(4, 3)
    bounds = (-1.0, 10.0, -1.0, 10.0)
    with FrameRenderer(SIZE, fill="myosin", bounds=bounds, backend=backend) as r:
        r.render(big)
        image = r.render(small)
        px = r.layout(small).to_pixels(small_centres)
        again = r.render(big)
        px_big = r.layout(big).to_pixels(big_centres)
    m_small = 6.0 * (np.arange(len(small_centres)) % 7) / 6.0
    m_big = 6.0 * (np.arange(len(big_centres)) % 7) / 6.0
    np.testing.assert_allclose(colours_at(image, px), colors.M_ACT.rgb(m_small), atol=2.5 / 255)
    np.testing.assert_allclose(colours_at(again, px_big), colors.M_ACT.rgb(m_big), atol=2.5 / 255)
    # nothing of the big frame is left over where the small one has no cells
    outside = r.layout(big).to_pixels(big_centres[-1:])
    np.testing.assert_allclose(colours_at(image, outside), [colors.BACKGROUND], atol=1 / 255)


@pytest.mark.parametrize("other", ["ggui", "raster"])
def test_backends_agree(other):
    if other == "ggui" and not vulkan_available():
        pytest.skip(f"offscreen Vulkan unavailable: {movie.probe_vulkan().detail}")
    frame, _ = honeycomb(7, 6)
    pull_right_edge(frame)
    images = []
    for name in (other, "mpl"):
        with FrameRenderer(SIZE, color="tension", backend=name) as r:
            images.append(r.render(frame).astype(int))
    differs = np.abs(images[0] - images[1]).max(axis=2) > 40
    assert differs.mean() < 0.03  # only along the antialiased edges of lines and arrows


def test_scales_are_the_stated_colormaps():
    import matplotlib

    viridis, plasma, rdbu = (matplotlib.colormaps[n] for n in ("viridis", "plasma", "RdBu_r"))
    np.testing.assert_allclose(colors.M_ACT.rgb([0.0, 6.0, 9.0]),
                               [viridis(0.0)[:3], viridis(1.0)[:3], viridis(1.0)[:3]])
    np.testing.assert_allclose(colors.MYOSIN.rgb([-1.0, 2.0]), [plasma(0.0)[:3], plasma(1.0)[:3]])
    # tension: the diverging map's centre (white) sits at T = 0, not mid-range
    np.testing.assert_allclose(colors.TENSION.rgb([0.0]), [rdbu(0.5)[:3]], atol=0.01)
    np.testing.assert_allclose(colors.TENSION.rgb([-0.2, 0.8]), [rdbu(0.0)[:3], rdbu(1.0)[:3]])
    # equal steps either side of 0 are equally far from white: the scale is centred at 0
    lo, hi = colors.TENSION.normalize([-0.1, 0.4])
    assert lo == pytest.approx(0.25) and hi == pytest.approx(0.75)


def moving_frames(n):
    frame, _ = honeycomb(5, 4)
    frames = []
    for k in range(n):
        f = dict(frame, t=0.5 * k, step=50 * k, x=frame["x"] + [0.1 * k, 0.0])
        frames.append(f)
    return frames


def test_mp4_decodes_to_frames_of_the_size(tmp_path):
    import imageio_ffmpeg

    out = render_frames(moving_frames(4), tmp_path / "m.mp4", size=(160, 120), fps=5,
                        progress=False)
    reader = imageio_ffmpeg.read_frames(str(out))
    meta = next(reader)
    frames = [np.frombuffer(b, np.uint8).reshape(120, 160, 3) for b in reader]
    assert tuple(meta["size"]) == (160, 120)
    assert len(frames) == 4
    # lossy, but a white background stays white and the tissue is grey
    assert frames[0][2, 2].min() > 240
    assert frames[0].mean() < 250


@pytest.mark.parametrize("backend", ["raster", "mpl"])
def test_mp4_colours_decode_as_drawn(tmp_path, backend):
    """The yuv420p frames (written directly or converted) decode to the rendered colours."""
    import imageio_ffmpeg

    frames = moving_frames(3)
    bounds = movie_bounds(frames)
    out = render_frames(frames, tmp_path / "m.mp4", size=(320, 240), backend=backend,
                        progress=False)
    reader = imageio_ffmpeg.read_frames(str(out))
    next(reader)
    decoded = [np.frombuffer(b, np.uint8).reshape(240, 320, 3).astype(int) for b in reader]
    assert len(decoded) == 3
    with FrameRenderer((320, 240), bounds=bounds, backend=backend) as r:
        drawn = r.render(frames[1]).astype(int)
    err = np.abs(decoded[1] - drawn).max(axis=2)
    assert np.median(err) <= 6 and np.mean(err > 40) < 0.05  # lossy only near edges


def test_mp4_keeps_the_yuv_codes_of_flat_colours(tmp_path):
    """ffmpeg is told the frames' colours (BT.709, limited range), so it passes them to x264
    unconverted: flat colours decode to the very codes written (a conversion shifted them by
    up to 5), and the stream says BT.709."""
    import subprocess

    import imageio_ffmpeg

    from t1taichi.render.encode import Mp4Writer

    rgb = np.zeros((64, 64, 3), np.uint8)
    rgb[:] = (200, 120, 40)
    rgb[:, 32:] = (30, 60, 220)
    yuv = rgb_to_yuv420(rgb)
    with Mp4Writer(tmp_path / "flat.mp4", (64, 64), fps=10) as writer:
        for _ in range(3):
            writer.write(yuv)
    ffmpeg = imageio_ffmpeg.get_ffmpeg_exe()
    raw = subprocess.run([ffmpeg, "-loglevel", "error", "-i", str(tmp_path / "flat.mp4"),
                          "-f", "rawvideo", "-pix_fmt", "yuv420p", "-"],
                         capture_output=True, check=True).stdout
    decoded = np.frombuffer(raw, np.uint8).reshape(3, -1)
    assert (decoded == yuv).all()
    info = subprocess.run([ffmpeg, "-hide_banner", "-i", str(tmp_path / "flat.mp4")],
                          capture_output=True, text=True).stderr
    assert "yuv420p(tv, bt709, progressive)" in info


def test_yuv_frame_equals_converted_picture():
    """The raster backend's direct yuv420p frame is the RGB picture, converted."""
    frame, _ = honeycomb(7, 6)
    pull_right_edge(frame)
    with FrameRenderer(SIZE, color="tension", backend="raster") as r:
        rgb = r.render(frame)
        yuv = r.render_yuv(frame).astype(int)
    assert np.abs(yuv - rgb_to_yuv420(rgb)).max() <= 1


def test_png_directory(tmp_path):
    from PIL import Image

    out = render_frames(moving_frames(3), tmp_path / "pngs", size=(100, 80), backend="mpl",
                        progress=False)
    files = sorted(p.name for p in out.iterdir())
    assert files == ["frame_00000.png", "frame_00001.png", "frame_00002.png"]
    assert np.asarray(Image.open(out / files[0])).shape == (80, 100, 3)


def test_fixed_bounds_cover_every_frame(tmp_path):
    from PIL import Image

    frames = moving_frames(3)  # the tissue moves right by 0.1 a per frame
    out = render_frames(frames, tmp_path / "p", size=(200, 160), backend="mpl", progress=False)
    first, last = (np.asarray(Image.open(out / f"frame_0000{i}.png")) for i in (0, 2))
    assert not np.array_equal(first, last)  # the same view: the tissue is seen to move
    # the view is the union of all frames, so the first frame leaves room on the right
    tissue = (first < 250).any(axis=2)
    tissue[:, :] &= ~panel_mask(Layout((200, 160), union_bounds(frames)))
    cols = np.nonzero(tissue.any(axis=0))[0]
    assert cols[0] > 1 and cols[-1] < 200 - 2


def test_auto_is_raster_on_the_cpu(capsys):
    with FrameRenderer((64, 64), backend="auto") as r:
        assert r.backend == ("ggui" if movie._gpu_runtime() and vulkan_available() else "raster")
    assert capsys.readouterr().err == ""


def test_auto_on_a_gpu_falls_back_with_one_line(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(movie, "_gpu_runtime", lambda: True)
    monkeypatch.setattr(movie, "probe_vulkan", lambda: VulkanProbe(False, "forced by a test"))
    with FrameRenderer((64, 64), backend="auto") as r:
        assert r.backend == "raster"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1
    assert "Vulkan is unavailable" in err[0] and "forced by a test" in err[0]
    assert "raster" in err[0]
    render_frames(moving_frames(2), tmp_path / "pngs", size=(64, 64), progress=False)
    captured = capsys.readouterr()
    assert len((captured.out + captured.err).strip().splitlines()) == 1
    with pytest.raises(RuntimeError, match="unavailable"):
        FrameRenderer((64, 64), backend="ggui")


def test_probe_is_cached():
    assert movie.probe_vulkan() is movie.probe_vulkan()
    assert isinstance(vulkan_available(), bool)


@pytest.mark.parametrize("kwargs", [dict(color="stress"), dict(fill="type2"),
                                    dict(backend="opengl"), dict(size=(10, 10)),
                                    dict(bounds=(1.0, 0.0, 0.0, 1.0))])
def test_bad_arguments(kwargs):
    with pytest.raises(InputError):
        FrameRenderer(**{"backend": "mpl", **kwargs})


def test_frame_missing_an_entry():
    frame, _ = honeycomb(2, 2)
    del frame["tension"]
    with FrameRenderer((64, 64), color="myosin", backend="mpl") as r:
        r.render(frame)  # tension is not needed for a myosin picture
    with FrameRenderer((64, 64), color="tension", backend="mpl") as r:
        with pytest.raises(InputError, match="tension"):
            r.render(frame)


def test_movie_needs_even_size(tmp_path):
    with pytest.raises(InputError, match="even"):
        render_frames(moving_frames(1), tmp_path / "m.mp4", size=(101, 100), progress=False)
    with pytest.raises(InputError, match="mp4"):
        render_frames(moving_frames(1), tmp_path / "m.gif", progress=False)


def tissue_box(image, layout):
    """(x0, y0, x1, y1) of the non-background pixels outside the panel."""
    ink = (image < 250).any(axis=2) & ~panel_mask(layout)
    rows, cols = np.nonzero(ink.any(axis=1))[0], np.nonzero(ink.any(axis=0))[0]
    return cols[0], rows[0], cols[-1] + 1, rows[-1] + 1


@pytest.mark.parametrize("shape, side", [((14, 4), "bottom"), ((3, 12), "right")])
def test_tissue_fills_the_frame_beside_its_panel(shape, side):
    frame, _ = honeycomb(*shape)
    with FrameRenderer((512, 512), backend="raster") as r:
        image = r.render(frame)
        layout = r.layout(frame)
    assert layout.panel_side == side
    x0, y0, x1, y1 = tissue_box(image, layout)
    assert max((x1 - x0) / 512, (y1 - y0) / 512) > 0.9
    px0, py0, pw, ph = layout.panel_box  # the panel lies beside the tissue, not over it
    assert (px0 >= x1) if side == "right" else (py0 >= y1)


@pytest.mark.parametrize("shape", [(14, 4), (3, 12)])
@pytest.mark.parametrize("size", [(320, 320), (1024, 1024)])
def test_text_stays_inside_the_picture(shape, size):
    frame, _ = honeycomb(*shape)
    frame.update(t=123456.78, step=123456789, phase=2)
    with FrameRenderer(size, color="tension", fill="myosin", backend="raster") as r:
        image = r.render(frame)
        x0, y0, x1, y1 = r._panel(r.layout(frame)).box
    ink = (image[y0:y1, x0:x1] < 128).any(axis=2)
    assert ink.any()
    # nothing dark on the panel's outer rim: no text runs off its box
    assert not ink[:, -2:].any() and not ink[-2:, :].any() and not ink[:2, :].any()


def test_movie_has_one_frame_per_input(tmp_path):
    import imageio_ffmpeg

    out = render_frames(moving_frames(7), tmp_path / "m.mp4", size=(96, 64), progress=False)
    reader = imageio_ffmpeg.read_frames(str(out))
    assert tuple(next(reader)["size"]) == (96, 64)
    assert sum(1 for _ in reader) == 7


def test_movie_progress_in_a_log_is_a_line_per_tenth(tmp_path, capsys):
    render_frames(moving_frames(20), tmp_path / "m.mp4", size=(96, 64))
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("render (")]
    assert len(lines) == 10 and lines[-1].split(": ")[1].startswith("100% 20/20 frame")


def test_junction_width_scales_with_the_frame():
    frame, _ = honeycomb(7, 6)
    widths = [Layout(s, union_bounds([frame])).line_width for s in ((256, 256), (1024, 1024))]
    assert widths[1] == pytest.approx(4 * widths[0], rel=0.05) and widths[1] >= 3


def test_time_label_from_glyphs_matches_pillow():
    """The time label laid out from cached glyph masks looks like Pillow's own text: the
    same ink in the same place, up to a pixel of kerning and rounding per glyph."""
    from PIL import Image, ImageDraw

    from t1taichi.render import overlay

    line = "t = 1234.5 t*"
    glyphs = overlay._glyphs(30, True)
    grey = np.full((50, 260), 255, np.int32)
    glyphs.draw(grey, (4, 6), line, 0)
    img = Image.new("L", (260, 50), 255)
    ImageDraw.Draw(img).text((4, 6), line, fill=0, font=overlay._font(30, True))
    ref = np.asarray(img).astype(int)
    assert abs(glyphs.length(line) - overlay._font(30, True).getlength(line)) <= len(line)
    ink, ref_ink = grey < 128, ref < 128
    assert abs(ink.sum() - ref_ink.sum()) <= 0.05 * ref_ink.sum()
    cols = np.nonzero(ink.any(axis=0))[0]
    ref_cols = np.nonzero(ref_ink.any(axis=0))[0]
    assert abs(cols[0] - ref_cols[0]) <= 1 and abs(cols[-1] - ref_cols[-1]) <= 3


def test_ffmpeg_failure_is_reported(tmp_path):
    from t1taichi.render.encode import Mp4Writer

    writer = Mp4Writer(tmp_path / "no" / "such" / "dir" / "m.mp4", (64, 48), fps=10)
    with pytest.raises(RuntimeError, match="ffmpeg failed"):
        for _ in range(50):
            writer.write(np.zeros(64 * 48 * 3 // 2, np.uint8))
        writer.close()


def test_a_cell_of_no_area_is_fanned_from_its_vertex_mean():
    from t1taichi.render.drawing import cell_areas_centroids

    frame, _ = honeycomb(3, 2)
    x = frame["x"].copy()
    first = frame["cell_vertices"][:6]
    x[first] = x[first[0]] + np.linspace(0.0, 1.0, 6)[:, None] * [1.0, 0.0]  # on a line
    area, centroid = cell_areas_centroids(dict(frame, x=x))
    assert area[0] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(centroid[0], x[first].mean(axis=0))
    assert np.isfinite(centroid).all() and (area[1:] > 0).all()
