"""Hardware: hand drivers behind :class:`~byogg.hw.base.Prosthesis`, live camera and EMG sources
behind :class:`~byogg.hw.sources.CameraSource` and :class:`~byogg.hw.sources.EmgSource`.

Imports only the foundation (``byogg.types``, ``byogg.geometry``, ``byogg.registry``, ``byogg.validate``,
``byogg.errors``). Importing this package registers the hand drivers ``simulated`` and ``serial``, the
cameras ``uvc``, ``realsense`` and ``video`` and the EMG sources ``lsl``, ``serial`` and ``keyboard``;
their optional dependencies (the ``hw`` extra) load only when a component is created. The sources
that read byogg's files (``folder``, ``csv``) and the simulated ones (``sim``) register in
``byogg.live``. The hardware protocols and their wiring: docs/hardware.md.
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
