"""Hardware: hand drivers behind :class:`~byogg.hw.base.Prosthesis`, live camera and EMG sources
behind :class:`~byogg.hw.sources.CameraSource` and :class:`~byogg.hw.sources.EmgSource`.

Imports only ``byogg.types``, ``byogg.errors``, ``byogg.geometry`` and ``byogg.registry``.
Importing this package registers the ``simulated`` driver.
"""

import byogg.hw.cameras  # noqa: F401  (registers the uvc, realsense and video cameras)
from byogg.hw import emg, serial_hand  # noqa: F401  (registers the EMG sources and the serial hand)
from byogg.hw.base import PROSTHESIS, THUMB_PRESHAPES, Prosthesis, ProsthesisState
from byogg.hw.simulated import CommandRecord, SimulatedProsthesis, SimulatedProsthesisConfig
from byogg.hw.sources import CAMERA, EMG, CameraSource, Clock, EmgSample, EmgSource

__all__ = [
    "CAMERA",
    "EMG",
    "CameraSource",
    "Clock",
    "EmgSample",
    "EmgSource",
    "PROSTHESIS",
    "THUMB_PRESHAPES",
    "Prosthesis",
    "ProsthesisState",
    "CommandRecord",
    "SimulatedProsthesis",
    "SimulatedProsthesisConfig",
]
