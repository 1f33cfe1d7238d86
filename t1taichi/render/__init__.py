"""Rendering frames: offscreen Taichi GGUI, with a matplotlib fallback; PNG frames and MP4.

Importing this package does not import or initialise Taichi; a GGUI renderer initialises it
on first use unless the process already has.  See ``docs/RENDERING.md``.
"""

from t1taichi.render.movie import (
    FrameRenderer,
    VulkanProbe,
    probe_vulkan,
    render_frames,
    vulkan_available,
)

__all__ = ["FrameRenderer", "VulkanProbe", "probe_vulkan", "render_frames",
           "vulkan_available"]
