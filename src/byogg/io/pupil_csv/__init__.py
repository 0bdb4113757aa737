"""Plain-CSV pupil recordings, trial tables and the pupil analysis' output tables.

**Plain CSV recording** (header required; ``,``, ``;`` or tab separated; names are
case-insensitive; an empty cell, ``nan`` or ``NA`` is a missing value, a diameter <= 0 too)::

    t_s,pd_left_mm,pd_right_mm[,gaze direction columns][,fixation]

- time: ``t_s`` (also ``time_s``, ``timestamp_s``) or ``t_ms`` (``timestamp_ms``), the
  recording's clock;
- pupil: ``pd_left_mm``, ``pd_right_mm`` (also ``pupil_left_mm``, ``pupil_right_mm``);
- gaze direction, any one of: per eye ``gaze_dir_left_x/_y/_z`` and ``gaze_dir_right_x/_y/_z``
  (also ``gaze_direction_left_x``, ``gaze_left_x``, ...); binocular ``gaze_dir_x/_y/_z`` (also
  ``gaze_direction_x``, ``gaze_x/_y/_z``); or angles ``gaze_x_deg``, ``gaze_y_deg`` (horizontal and
  vertical, degrees, also ``gaze_azimuth_deg``/``gaze_elevation_deg``; converted to directions).
  Any unit vectors or vectors along the gaze work (only angles between them are used);
- fixation flag: ``fixation`` (also ``is_fixation``, ``fixation_flag``): 1/0, true/false,
  yes/no, or ``fixation``/``saccade``; or Pro Lab's ``eye_movement_type``.

**Trial table**, one of:

- byogg's: ``subject,method,trial,recording,start_s,stop_s`` (+ any columns, kept as extra,
  e.g. ``object``, ``outcome``). ``recording`` is a Glasses 3 folder, a ``.tsv`` export (``#name``
  for one recording of a multi-recording export) or a ``.csv``, relative to the table's folder
  (or absolute). ``start_s``/``stop_s`` are in the recording's clock; empty = recording start/end.
- the trial logger's own log (the authors' ``chrono`` module): ``Trial, Subject, Object, Outcome,
  Total Time, Start, Stop, Folder`` (wall-clock Start/Stop, one Glasses 3 recording per trial,
  started and stopped with the trial). The window is the first ``Total Time`` seconds of the
  recording in ``Folder`` (relative to ``recordings_dir``, default the log's folder). It has no
  method column unless one was added (``Method``); otherwise the method is given by the caller.

Its parts: :mod:`~byogg.io.pupil_csv.recording` (recordings),
:mod:`~byogg.io.pupil_csv.trial_table` (trial tables) and :mod:`~byogg.io.pupil_csv.outputs`
(``pupil_trials.csv`` and the other output tables of ``byogg analyze pupil``).
"""

from byogg.io.pupil_csv.outputs import (
    PUPIL_TRIALS_COLUMNS,
    dataclass_rows,
    write_pupil_trials_csv,
    write_rows_csv,
)
from byogg.io.pupil_csv.recording import read_pupil_csv, write_pupil_csv
from byogg.io.pupil_csv.trial_table import CHRONO_COLUMNS, TRIAL_COLUMNS, read_trial_table, write_trial_table

__all__ = [
    "read_pupil_csv",
    "write_pupil_csv",
    "read_trial_table",
    "write_trial_table",
    "TRIAL_COLUMNS",
    "CHRONO_COLUMNS",
    "PUPIL_TRIALS_COLUMNS",
    "write_pupil_trials_csv",
    "write_rows_csv",
    "dataclass_rows",
]
