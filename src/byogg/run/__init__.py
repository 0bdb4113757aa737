"""Orchestration of a run: its configuration document, the replay of a recording, and the run outputs.

``byogg run SEQ --out OUT`` is :func:`run_to_dir`; :func:`replay_sequence` is the same without files.
"""

from byogg.run.config import (
    RunConfig,
    TriggerSpec,
    load_run_config,
    run_config_from_dict,
    run_config_table,
    stage_specs,
)
from byogg.run.outputs import summary_lines, write_run
from byogg.run.replay import replay_sequence, run_to_dir
from byogg.run.result import FramePose, RunResult

__all__ = [
    "FramePose",
    "RunConfig",
    "RunResult",
    "TriggerSpec",
    "load_run_config",
    "replay_sequence",
    "run_config_from_dict",
    "run_config_table",
    "run_to_dir",
    "stage_specs",
    "summary_lines",
    "write_run",
]
