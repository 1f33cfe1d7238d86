"""MP4 encoding: yuv420p frames piped to ffmpeg's x264, encoding while the next frame is drawn.

Frames reach ffmpeg already in its output pixel format, planar yuv420p (BT.709 matrix, limited
range, chroma the mean of each 2 × 2 block), so ffmpeg does not convert colours: converting
RGB there takes about as long as encoding a 1024² frame.  The raster backend writes this
format directly (:meth:`t1taichi.render.raster.RasterBackend.draw_yuv`); pictures from the
other backends are converted by :func:`rgb_to_yuv420`.  ffmpeg is told these colours for its
input as well as its output (:data:`_BT709`), so it hands the frames to x264 as they are, and
the stream is tagged BT.709 so that players decode the colours that were meant.

x264 runs with CRF :data:`CRF`, preset :data:`PRESET` with :data:`X264_PARAMS` and
:data:`THREADS` thread(s): at a fixed CRF the preset trades encoding time against file size,
not picture quality.  On the hexagonal run's 1024² frames (2-core Xeon, one thread)
``ultrafast`` with B-frames takes ≈ 3.7 ms of CPU a frame at ≈ 23 kB (≈ 2.8 ms of which an
unchanging frame costs too), ``superfast`` ≈ 7 ms at ≈ 12 kB; ``ultrafast`` alone is ≈ 5 %
faster than with B-frames but ≈ 1.7× larger.
Frames are handed to a writer thread through a queue of :data:`QUEUE_FRAMES`, so that the
pipe write (which blocks while ffmpeg is busy) overlaps with drawing the next frame; the
pipe's buffer is widened to 1 MB on Linux, so that a frame goes over in a few writes.
"""

from __future__ import annotations

import contextlib
import queue
import subprocess
import tempfile
import threading
from pathlib import Path

import numpy as np

__all__ = ["YUV_COEFFICIENTS", "CRF", "PRESET", "yuv_codes", "rgb_to_yuv420", "grey_luma",
           "Mp4Writer"]

#: BT.709 luma weights of red and blue (green takes the rest).
YUV_COEFFICIENTS = (0.2126, 0.0722)
#: x264 constant rate factor: 18 keeps thin junction lines and text crisp.
CRF = 18
PRESET = "ultrafast"
#: x264 options on top of the preset: B-frames (``ultrafast`` has none) make the file ≈ 40 %
#: smaller for ≈ 5 % more encoding time.
X264_PARAMS = "bframes=3:b-adapt=0"
#: x264 threads: one, since the frames are drawn in another process at the same time (two
#: threads cost ≈ 20 % more CPU time for the same movie).
THREADS = 1
QUEUE_FRAMES = 2
#: The frames' colours (BT.709, limited range), given for the input as well as the output:
#: told only for the output, ffmpeg converts the frames (≈ 2 ms of CPU a 1024² frame, and
#: the codes come back shifted).
_BT709 = ["-colorspace", "bt709", "-color_primaries", "bt709", "-color_trc", "bt709",
          "-color_range", "tv"]


def _luma(rgb):
    """BT.709 luma in [0, 1] of (..., 3) colours in [0, 1]."""
    kr, kb = YUV_COEFFICIENTS
    return kr * rgb[..., 0] + (1.0 - kr - kb) * rgb[..., 1] + kb * rgb[..., 2]


def yuv_codes(rgb):
    """yuv420p code values of colours: BT.709, limited range, as floats (not rounded).

    The conversion is linear in RGB: blending colours, or averaging them over a 2 × 2 chroma
    block, commutes with it.

    Parameters
    ----------
    rgb : (..., 3) array_like
        Colours in [0, 1].

    Returns
    -------
    (..., 3) float
        Y in [16, 235], U and V in [16, 240].
    """
    rgb = np.asarray(rgb)
    kr, kb = YUV_COEFFICIENTS
    luma = _luma(rgb)
    return np.stack([16.0 + 219.0 * luma,
                     128.0 + 224.0 * (rgb[..., 2] - luma) / (2.0 * (1.0 - kb)),
                     128.0 + 224.0 * (rgb[..., 0] - luma) / (2.0 * (1.0 - kr))], axis=-1)


def rgb_to_yuv420(rgb):
    """Convert a picture to a planar yuv420p frame (BT.709, limited range).

    Parameters
    ----------
    rgb : (height, width, 3) uint8
        Height and width even.

    Returns
    -------
    (width * height * 3 // 2,) uint8
        The Y plane (height, width), then U and V (height / 2, width / 2).
    """
    c = rgb.astype(np.float32) / 255.0
    luma = 16.0 + 219.0 * _luma(c)
    # the mean of each 2 x 2 block (four strided views: much faster than a 5-d mean)
    mean = yuv_codes(0.25 * (c[0::2, 0::2] + c[0::2, 1::2] + c[1::2, 0::2] + c[1::2, 1::2]))
    planes = (luma, mean[..., 1], mean[..., 2])
    return np.concatenate([(p + 0.5).astype(np.uint8).ravel() for p in planes])


def grey_luma(grey):
    """Y code values (BT.709, limited range) of grey levels.

    Parameters
    ----------
    grey : array_like of uint8
        Grey levels 0 ... 255 (R = G = B).

    Returns
    -------
    uint8 array of the same shape
    """
    return _GREY_LUMA[np.asarray(grey, dtype=np.uint8)]


_GREY_LUMA = (16.0 + 219.0 * np.arange(256) / 255.0 + 0.5).astype(np.uint8)


class Mp4Writer:
    """An H.264 MP4 written from yuv420p frames by ffmpeg (imageio-ffmpeg's binary).

    Parameters
    ----------
    path : str or path
    size : (int, int)
        Width and height in pixels, both even.
    fps : float
        Frames per second.

    Examples
    --------
    >>> with Mp4Writer("m.mp4", (64, 48), fps=10) as movie:              # doctest: +SKIP
    ...     movie.write(rgb_to_yuv420(np.zeros((48, 64, 3), np.uint8)))
    """

    def __init__(self, path, size, fps):
        import imageio_ffmpeg

        self.path = Path(path)
        self.size = (int(size[0]), int(size[1]))
        self._frame_bytes = self.size[0] * self.size[1] * 3 // 2
        self._stderr = tempfile.TemporaryFile()
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-hide_banner", "-loglevel", "error",
               "-f", "rawvideo", "-pix_fmt", "yuv420p", "-s", f"{self.size[0]}x{self.size[1]}",
               "-r", f"{float(fps)}", *_BT709, "-i", "-", "-an", "-c:v", "libx264",
               "-preset", PRESET, "-crf", str(CRF), "-x264-params", X264_PARAMS,
               "-threads", str(THREADS), "-pix_fmt", "yuv420p", *_BT709,
               "-movflags", "+faststart", "-f", "mp4", str(path)]
        self._ffmpeg = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.DEVNULL,
                                        stderr=self._stderr)
        _widen_pipe(self._ffmpeg.stdin)
        self._queue = queue.Queue(maxsize=QUEUE_FRAMES)
        self._error = None
        self._thread = threading.Thread(target=self._pump, name="t1taichi-mp4", daemon=True)
        self._thread.start()
        self.frames = 0

    def _pump(self):
        while (frame := self._queue.get()) is not None:
            if self._error is None:
                try:
                    self._ffmpeg.stdin.write(memoryview(frame))
                except OSError as err:  # re-raised in the caller's thread
                    self._error = err

    def _failure(self, what):
        self._stderr.seek(0)
        lines = self._stderr.read().decode(errors="replace").strip().splitlines()
        return RuntimeError(f"ffmpeg failed {what}: {lines[-1] if lines else 'no message'} "
                            f"(exit status {self._ffmpeg.poll()})")

    def write(self, yuv):
        """Queue one frame for encoding.

        Parameters
        ----------
        yuv : (width * height * 3 // 2,) uint8
            A frame from :func:`rgb_to_yuv420` or the raster backend; not modified afterwards.

        Raises
        ------
        ValueError
            If the frame has the wrong number of bytes.
        RuntimeError
            If ffmpeg failed on an earlier frame.
        """
        if yuv.nbytes != self._frame_bytes:
            raise ValueError(f"a {self.size[0]} x {self.size[1]} yuv420p frame has "
                             f"{self._frame_bytes} bytes, not {yuv.nbytes}")
        if self._error is not None:
            self._ffmpeg.wait()
            raise self._failure("while encoding") from self._error
        self._queue.put(np.ascontiguousarray(yuv))
        self.frames += 1

    def _stop(self):
        """End the writer thread and ffmpeg's input; return ffmpeg's exit status."""
        self._queue.put(None)
        self._thread.join()
        self._thread = None
        with contextlib.suppress(OSError):
            self._ffmpeg.stdin.close()
        return self._ffmpeg.wait()

    def close(self):
        """Encode the queued frames, finish the file and wait for ffmpeg."""
        if self._thread is None:
            return
        code = self._stop()
        try:
            if self._error is not None or code != 0:
                raise self._failure("while encoding" if self.frames else "to start")
        finally:
            self._stderr.close()

    def discard(self):
        """Stop ffmpeg and remove what it wrote (nothing is raised)."""
        if self._thread is None:
            return
        self._error = self._error or OSError("discarded")  # the pump drops what is queued
        with contextlib.suppress(OSError):
            self._ffmpeg.kill()
        self._stop()
        self._stderr.close()
        self.path.unlink(missing_ok=True)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def _widen_pipe(pipe, size=1 << 20):
    """Ask Linux for a pipe buffer of ``size`` bytes (default 64 kB), so that a frame goes
    to ffmpeg in a few writes rather than dozens; elsewhere, or if refused, nothing."""
    with contextlib.suppress(AttributeError, OSError):
        import fcntl

        fcntl.fcntl(pipe.fileno(), fcntl.F_SETPIPE_SZ, size)
