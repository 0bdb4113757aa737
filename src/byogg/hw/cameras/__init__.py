"""Hardware camera sources, registered in :data:`byogg.hw.sources.CAMERA` on import.

- ``uvc``: a USB camera through OpenCV (index or device path; size, rate, MJPG; intrinsics file).
- ``realsense``: an Intel RealSense camera (pyrealsense2, the ``hw`` extra): colour, optional depth
  aligned to colour, intrinsics from the device.
- ``video``: a video file played as a camera, at its own rate or every frame as fast as asked.

Each runs its device in a capture thread that keeps the newest frame only (``_latest``); the
devices are opened by ``open(clock)``, never by the factory, so ``CAMERA.create(name)`` needs no
hardware. Documented in ``docs/hardware.md`` ("Cameras").
"""

from byogg.hw.cameras.realsense import RealsenseCamera, RealsenseConfig
from byogg.hw.cameras.uvc import UvcCamera, UvcConfig
from byogg.hw.cameras.video import VideoCamera, VideoConfig

__all__ = ["RealsenseCamera", "RealsenseConfig", "UvcCamera", "UvcConfig", "VideoCamera", "VideoConfig"]
