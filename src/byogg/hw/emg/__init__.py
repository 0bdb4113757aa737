"""Live EMG sources (registered in :data:`~byogg.hw.sources.EMG`): ``lsl``, ``serial``, ``keyboard``.

Each one gives two envelopes (open, close) on the session clock, every sample once
(:class:`~byogg.hw.sources.EmgSource`). The optional packages they need (pylsl, pyserial: the
``hw`` extra) are imported by their factories and ``open()``, never here.
"""

from byogg.hw.emg.keyboard import KeyboardEmg, KeyboardEmgConfig
from byogg.hw.emg.lsl import LslEmg, LslEmgConfig
from byogg.hw.emg.serial_line import DeviceClock, SerialEmg, SerialEmgConfig, parse_emg_line

__all__ = [
    "KeyboardEmg",
    "KeyboardEmgConfig",
    "LslEmg",
    "LslEmgConfig",
    "DeviceClock",
    "SerialEmg",
    "SerialEmgConfig",
    "parse_emg_line",
]
