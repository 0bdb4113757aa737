"""The configuration of a live session: the run configuration's tables plus a ``[live]`` table.

```toml
[pipeline]                # as for `byogg run` (byogg.run.config): the stages, cloud, selection, seed ...
[pipeline.depth]
name = "sensor"
[controller]              # byogg.control.ControllerConfig: t_grasp_s, hold_s, release_s, ...
[trigger]                 # the EMG start trigger: a byogg.control.TRIGGER detector
name = "cocontraction"
params = { threshold_norm = 2.5 }

[live]
command_hz = 30.0         # the most hand commands per second (go_home never waits)
camera_stall_s = 0.5      # no frame for this long: safe state (camera_stall)
emg_lost_s = 0.5          # no EMG sample for this long: safe state (emg_lost); 0 = off (event-only sources)
emg_wait_s = 0.1          # a frame waits this long at most for the EMG samples up to its capture time
worker_timeout_s = 5.0    # a perception job (D0 + cloud + grasps, or one approach step) longer: worker_timeout
max_lag_frames = 2        # more approach frames waiting than this: the worker tracks every second one
max_pending_frames = 90   # approach frames waiting for the worker; more are dropped (counted)
status = true             # the one-line console status
record = "sessions/s01"   # --record DIR (absent: no recording)
view = "none"             # "none" | "rerun" | "rerun:FILE.rrd" | "rerun+http://HOST:PORT/proxy"
max_attempts = 10         # optional: end the session after this many attempts
duration_s = 600.0        # optional: no new attempt after this long; the session ends once IDLE
[live.camera]             # a byogg.hw.CAMERA source (`byogg list camera`)
name = "uvc"
params = { device = "/dev/video0", intrinsics = "calib/palm.txt" }
[live.emg]                # a byogg.hw.EMG source (`byogg list emg`)
name = "lsl"
params = { stream_name = "EMG" }
[live.hand]               # a byogg.hw.PROSTHESIS driver (`byogg list prosthesis`); default "simulated"
name = "simulated"
```

Every key is optional except the camera and the EMG source, which a session must name (in the file or with
``--camera``/``--emg``). ``[trigger] source`` is ``"emg"`` in a live session (the default here); ``frame`` is
refused. The command line overrides the file (:func:`build_live_config`), then ``--set KEY=VALUE`` any key.
With ``--trials N`` (the ``sim`` components), the study the sim world simulates gives every run key the file,
the options and ``--set`` leave unset (:func:`with_study_settings`). :func:`live_config_table` is the complete
document (every component's params resolved): a recorded session
keeps it, and ``byogg live --config`` of it runs the same setup again.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any

import byogg.live.sources  # noqa: F401  (registers the folder camera and the csv EMG source, which a config names)
from byogg.components import component_params
from byogg.errors import ConfigError
from byogg.hw.base import PROSTHESIS
from byogg.hw.sources import CAMERA, EMG
from byogg.io.toml import parse_with_overrides, read_toml
from byogg.live.sim.study import study_run_table
from byogg.live.view_target import parse_view
from byogg.pipeline import PipelineConfig, StageSpec
from byogg.registry import Registry
from byogg.run.config import (
    RunConfig,
    override_components,
    resolved_params,
    run_config_from_dict,
    run_config_table,
)
from byogg.validate import check_bool, check_int, check_positive, fail

__all__ = [
    "LiveConfig",
    "LiveSettings",
    "build_live_config",
    "live_config_from_dict",
    "live_config_table",
    "with_study_settings",
]

_COMPONENTS: dict[str, Registry] = {"camera": CAMERA, "emg": EMG, "hand": PROSTHESIS}
_RUN_TABLES = ("pipeline", "controller", "trigger")
_PIPELINE_FIELDS = frozenset(f.name for f in fields(PipelineConfig))


@dataclass(frozen=True)
class LiveSettings:
    """The ``[live]`` table: sources, hand, rates, watchdog times, sinks, stop conditions.

    Attributes:
        camera: the camera source (``name`` empty: not chosen yet; a session needs one).
        emg: the EMG source (``name`` empty: not chosen yet; a session needs one).
        hand: the hand driver (:data:`byogg.hw.PROSTHESIS`; default ``simulated``, which moves nothing real).
        command_hz: the most hand commands per second.
        camera_stall_s: no frame for this long is a camera stall.
        emg_lost_s: no EMG sample for this long is a lost EMG source (0: never; for event-only sources).
        emg_wait_s: outside an approach, a frame waits this long at most for the EMG samples captured up to
            its capture time (the EMG stream's delivery lag), so that F0 is the first frame at or after the
            trigger, as in a replay.
        worker_timeout_s: the longest perception job.
        hand_timeout_s: the longest hand driver call; a driver that has not returned by then failed
            (``hand_error``; the session ends). Longer than the driver's own time-outs (the serial hand's 0.25 s).
        max_lag_frames: when more approach frames than this wait for the worker (after a slow reference), it
            tracks every second one until it has caught up (the others are dropped and counted).
        max_pending_frames: approach frames allowed to wait for the worker (more are dropped and counted).
        status: print the one-line console status.
        record: the folder the session is recorded to (None: not recorded).
        view: ``"none"``, ``"rerun"`` (spawn a viewer), ``"rerun:FILE.rrd"`` or ``"rerun+http://HOST:PORT/proxy"``
            (a viewer or relay already running; :mod:`byogg.live.view_target`).
        max_attempts: end the session after this many attempts (None: no limit).
        duration_s: no new attempt after this long; the session ends once IDLE (None: no limit).
    """

    camera: StageSpec = StageSpec("")
    emg: StageSpec = StageSpec("")
    hand: StageSpec = StageSpec("simulated")
    command_hz: float = 30.0
    camera_stall_s: float = 0.5
    emg_lost_s: float = 0.5
    emg_wait_s: float = 0.1
    worker_timeout_s: float = 5.0
    hand_timeout_s: float = 1.0
    max_lag_frames: int = 2
    max_pending_frames: int = 90
    status: bool = True
    record: str | None = None
    view: str = "none"
    max_attempts: int | None = None
    duration_s: float | None = None

    def __post_init__(self) -> None:
        for name in ("command_hz", "camera_stall_s", "worker_timeout_s", "hand_timeout_s"):
            check_positive(f"live.{name}", getattr(self, name))  # finite and > 0
        check_positive("live.emg_lost_s", self.emg_lost_s, allow_zero=True)
        check_positive("live.emg_wait_s", self.emg_wait_s, allow_zero=True)
        check_int("live.max_lag_frames", self.max_lag_frames, min_value=1)
        check_int("live.max_pending_frames", self.max_pending_frames, min_value=1)
        check_bool("live.status", self.status)
        if self.record is not None and (not isinstance(self.record, str) or not self.record):
            fail("live.record", "a folder path", self.record)
        parse_view(self.view)
        if self.max_attempts is not None:
            check_int("live.max_attempts", self.max_attempts, min_value=1)
        if self.duration_s is not None:
            check_positive("live.duration_s", self.duration_s)


@dataclass(frozen=True)
class LiveConfig:
    """A live session's configuration: the pipeline, controller and EMG trigger (``run``) and ``[live]``."""

    run: RunConfig = field(default_factory=RunConfig)
    live: LiveSettings = field(default_factory=LiveSettings)

    def require_sources(self) -> None:
        """Check that the camera and the EMG source are chosen.

        Raises:
            ConfigError: one is not (naming the option and the table that set it).
        """
        for key in ("camera", "emg"):
            if not getattr(self.live, key).name:
                raise ConfigError(
                    f"live.{key}: expected a {key} source (--{key} NAME or [live.{key}] name = ...; "
                    f"see `byogg list {key}`), got none"
                )


def _component(key: str, data: Any) -> StageSpec:
    where = f"live.{key}"
    if isinstance(data, str):  # a bare name
        data = {"name": data}
    if not isinstance(data, dict):
        raise ConfigError(f"[{where}]: expected a table with 'name' and optional 'params', got {data!r}")
    unknown = sorted(set(data) - {"name", "params"})
    if unknown:
        raise ConfigError(f"[{where}]: unknown key(s) {unknown}; valid: ['name', 'params']")
    name, params = data.get("name", getattr(LiveSettings(), key).name), data.get("params", {})
    if not isinstance(name, str) or not isinstance(params, dict):
        raise ConfigError(f"[{where}]: 'name' must be a string and 'params' a table")
    if not name:
        if params:
            raise ConfigError(f"[{where}]: params given without a name")
        return StageSpec("")
    try:
        return StageSpec(name, component_params(_COMPONENTS[key], name, params))
    except ConfigError as exc:
        raise ConfigError(f"[{where}]: {exc}") from None


def _live_settings(data: Any) -> LiveSettings:
    if not isinstance(data, dict):
        raise ConfigError(f"[live]: expected a table, got {data!r}")
    valid = [f.name for f in fields(LiveSettings)]
    unknown = sorted(set(data) - set(valid))
    if unknown:
        raise ConfigError(f"[live]: unknown key(s) {unknown}; valid: {sorted(valid)}")
    kw: dict[str, Any] = {}
    for key, value in data.items():
        if key in _COMPONENTS:
            kw[key] = _component(key, value)
        elif key in ("command_hz", "camera_stall_s", "emg_lost_s", "emg_wait_s", "worker_timeout_s",
                     "duration_s") and (
            isinstance(value, int) and not isinstance(value, bool)
        ):
            kw[key] = float(value)
        else:
            kw[key] = value
    try:
        return LiveSettings(**kw)
    except ConfigError as exc:
        raise ConfigError(f"[live]: {exc}") from None


def live_config_from_dict(data: Mapping[str, Any]) -> LiveConfig:
    """Build a :class:`LiveConfig` from a parsed TOML document (unknown keys are errors, naming the key).

    Raises:
        ConfigError, UnknownComponentError: an unknown or misplaced key, an unknown component or a bad value.
    """
    doc = copy.deepcopy(dict(data))
    live = _live_settings(doc.pop("live", {}))
    trigger = doc.setdefault("trigger", {})
    if isinstance(trigger, dict):
        source = trigger.setdefault("source", "emg")
        if source != "emg":
            raise ConfigError(f"[trigger] source: expected 'emg' (a live session starts from the EMG trigger), "
                              f"got {source!r}")
        trigger.pop("frame", None)
    for key in sorted(set(doc) - set(_RUN_TABLES)):
        if key in _PIPELINE_FIELDS:  # a [pipeline] key at the top: the run configuration says where it lives
            run_config_from_dict({key: doc[key]})
        raise ConfigError(f"{key}: unknown key; valid: {', '.join(f'[{t}]' for t in (*_RUN_TABLES, 'live'))}")
    return LiveConfig(run=run_config_from_dict(doc), live=live)


def _lay_under(user: dict[str, Any], base: Mapping[str, Any]) -> dict[str, Any]:
    """``user`` with every key of ``base`` that it lacks, tables merged key by key. A component's table (one with
    a ``name`` in ``base``) that names another component is the user's alone (``base``'s params belong to the
    other one); without a name it is ``base``'s component."""
    out = dict(user)
    for key, value in base.items():
        if key not in out:
            out[key] = copy.deepcopy(value)
        elif isinstance(value, Mapping) and isinstance(out[key], dict):
            if "name" in value and out[key].get("name", value["name"]) != value["name"]:
                continue
            out[key] = _lay_under(out[key], value)
    return out


def with_study_settings(doc: Mapping[str, Any], trials: int) -> dict[str, Any]:
    """The document of ``byogg live --trials N``: ``trials`` in the params of every ``sim`` component (and, with
    a recording and no ``trials_csv`` of theirs, ``trials_csv = "RECORD/trials.csv"``), then the study's run
    tables (:func:`byogg.live.sim.study.study_run_table` of the sim world's study: its pipeline, the
    ``cocontraction`` trigger of ``trial.cocontraction``, its controller) under the document: every key of
    ``[pipeline]``, ``[controller]`` and ``[trigger]`` that ``doc`` does not set is the study's, every key it sets
    is kept (:func:`_lay_under`).

    Raises:
        ConfigError: no component is ``sim``; a bad component table; the study cannot be read.
    """
    out = copy.deepcopy(dict(doc))
    live = out.get("live", {})
    if not isinstance(live, dict):
        return out  # live_config_from_dict names the bad table
    specs = {key: _component(key, live[key]) for key in _COMPONENTS if key in live}
    sims = [key for key, spec in specs.items() if spec.name == "sim"]
    if not sims:
        names = {key: getattr(LiveSettings(), key).name for key in _COMPONENTS} | {k: s.name for k, s in specs.items()}
        raise ConfigError(f"--trials: expected the sim camera, EMG or hand (--camera sim ...), got "
                          f"camera={names['camera'] or '-'}, emg={names['emg'] or '-'}, hand={names['hand']}")
    record = live.get("record")
    csv = isinstance(record, str) and bool(record) and not any(specs[k].params.get("trials_csv") for k in sims)
    for key in sims:
        raw = live[key].get("params", {}) if isinstance(live[key], dict) else {}
        params = {**raw, "trials": trials}
        if csv:
            params["trials_csv"] = str(Path(record) / "trials.csv")
        live[key] = {"name": "sim", "params": params}
    try:
        world = _COMPONENTS[sims[0]].make_config("sim", live[sims[0]]["params"])
    except ConfigError as exc:
        raise ConfigError(f"[live.{sims[0]}]: {exc}") from None
    return _lay_under(out, study_run_table(world))


def build_live_config(
    config_path: str | Path | None = None,
    *,
    camera: str | None = None,
    emg: str | None = None,
    hand: str | None = None,
    record: str | Path | None = None,
    view: str | None = None,
    depth: str | None = None,
    grasps: str | None = None,
    odometry: str | None = None,
    seed: int | None = None,
    max_attempts: int | None = None,
    duration_s: float | None = None,
    status: bool | None = None,
    trials: int | None = None,
    overrides: tuple[str, ...] | list[str] = (),
) -> LiveConfig:
    """The configuration of ``byogg live``: the ``--config`` file (or the defaults), the options over it (a
    component name other than the file's drops the file's params), then each ``--set KEY=VALUE``; with
    ``trials`` (``--trials N``, the ``sim`` components), the study's settings for every run key still unset
    (:func:`with_study_settings`).

    Raises:
        ConfigError, UnknownComponentError: a missing or invalid file, an unknown key, a bad value (naming the
            file).
    """
    data: dict[str, Any] = read_toml(config_path) if config_path is not None else {}
    pipeline = data.get("pipeline", {})
    if isinstance(pipeline, dict):
        pipeline = override_components(pipeline, {"depth": depth, "grasps": grasps, "odometry": odometry})
        if seed is not None:
            pipeline["seed"] = seed
        if pipeline or "pipeline" in data:
            data["pipeline"] = pipeline
    live = data.setdefault("live", {})
    if isinstance(live, dict):
        for key, name in (("camera", camera), ("emg", emg), ("hand", hand)):
            if name is None:
                continue
            current = live.get(key)
            current_name = current.get("name") if isinstance(current, dict) else current
            if current_name != name:
                live[key] = {"name": name}
        for key, value in (("record", str(record) if record is not None else None), ("view", view),
                           ("max_attempts", max_attempts), ("duration_s", duration_s), ("status", status)):
            if value is not None:
                live[key] = value

    def parse(doc: dict[str, Any]) -> LiveConfig:
        return live_config_from_dict(doc if trials is None else with_study_settings(doc, trials))

    return parse_with_overrides(data, overrides, parse, config_path)


def live_config_table(cfg: LiveConfig) -> dict[str, Any]:
    """The complete TOML document of ``cfg`` (every component's params resolved to its config's defaults);
    :func:`live_config_from_dict` of it gives the same configuration."""
    table = run_config_table(cfg.run)
    table["trigger"].pop("frame", None)
    s = cfg.live
    live: dict[str, Any] = {}
    for f in fields(LiveSettings):
        value = getattr(s, f.name)
        if f.name in _COMPONENTS:
            if value.name:
                live[f.name] = {"name": value.name,
                                "params": resolved_params(_COMPONENTS[f.name], value.name, value.params)}
        elif value is not None:
            live[f.name] = value
    table["live"] = live
    return table
