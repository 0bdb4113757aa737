"""Orchestration of a run: its configuration file, the replay of a recording, and the run outputs.

``byogg run SEQ --out OUT`` is :func:`run_to_dir`; :func:`replay_sequence` is the same without files.
"""

from byogg.run.config import RunConfig, load_run_config, run_config_from_dict
from byogg.run.outputs import summary_lines, write_run
from byogg.run.replay import replay_sequence, run_to_dir
from byogg.run.result import FramePose, RunResult

__all__ = [
    "FramePose",
    "RunConfig",
    "RunResult",
    "load_run_config",
    "replay_sequence",
    "run_config_from_dict",
    "run_to_dir",
    "summary_lines",
    "write_run",
]
