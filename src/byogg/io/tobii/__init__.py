"""Readers (and writers) for Tobii eye-tracking files, and the loader of any accepted recording.

Accepted inputs (:func:`load_recording` picks by path):

- A **Tobii Pro Glasses 3 recording folder** (``recording.g3`` + ``gazedata.gz``, as copied
  from the glasses' SD card or downloaded through the glasses' web API), or a bare
  ``gazedata.gz`` (or an uncompressed ``gazedata``): :mod:`~byogg.io.tobii.g3`;
- A **Tobii Pro Lab TSV export** (``.tsv``/``.txt``; ``export.tsv#Recording name`` picks one
  recording of a multi-recording export): :mod:`~byogg.io.tobii.prolab`;
- A **plain CSV** (``.csv``): :mod:`byogg.io.pupil_csv`.

Corrupt lines are skipped and counted, a truncated gzip stream keeps what came before it,
out-of-order samples are dropped and counted: see :class:`~byogg.cogload.recording.ReadReport`.
:func:`write_synthetic_study` (:mod:`~byogg.io.tobii.study`) writes a synthetic study's
recordings in any of these formats with the trial table that lists them.
"""

from byogg.io.tobii.g3 import read_g3_events, read_g3_gazedata, read_g3_recording, write_g3_recording
from byogg.io.tobii.load import load_recording, load_recordings, split_fragment
from byogg.io.tobii.prolab import read_prolab_tsv, write_prolab_tsv
from byogg.io.tobii.study import write_synthetic_study

__all__ = [
    "read_g3_recording",
    "read_g3_gazedata",
    "read_g3_events",
    "write_g3_recording",
    "read_prolab_tsv",
    "write_prolab_tsv",
    "write_synthetic_study",
    "load_recording",
    "load_recordings",
    "split_fragment",
]
