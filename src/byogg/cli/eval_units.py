"""The units of ``byogg eval pipeline|depth|odometry`` (:mod:`byogg.parallel`), run by local workers or Ray tasks.

* pipeline: one sequence -> its run folder ``OUT/<name>`` (the marker) and its :class:`RunQuality`;
* depth: a chunk of images of a data set -> their metric rows and predict times (no files);
* odometry: one sequence -> its :class:`OdometryTrack` (no files; the driver writes the outputs).

Each worker process builds a component once and keeps it for the units it runs (the pipeline and the
odometry are reset per sequence, as in one process). The input folders are read by the workers: on
a cluster they must be at the same path on every node (docs/cluster.md).
"""

from __future__ import annotations

import pickle
import time
from pathlib import Path
from typing import Any

from byogg.cli.depth_cmd import make_estimator
from byogg.components import registries
from byogg.eval.depth import DepthBand, depth_metrics
from byogg.eval.odometry import OdometryTrack, track_sequence
from byogg.eval.pipeline import RunQuality, evaluate_run
from byogg.io.sequence import open_depth_dataset, open_sequence
from byogg.pipeline import Pipeline
from byogg.run.config import RunConfig
from byogg.run.replay import run_to_dir
from byogg.types import RgbFrame

__all__ = ["depth_estimator", "depth_unit", "odometry_components", "odometry_unit", "pipeline_for", "pipeline_unit"]

_CACHE: dict[str, tuple[bytes, Any]] = {}  # this process's component per kind: (its key, the instance)


def _cached(kind: str, key: Any, make: Any) -> Any:
    k = pickle.dumps(key)
    if kind not in _CACHE or _CACHE[kind][0] != k:
        _CACHE[kind] = (k, make())
    return _CACHE[kind][1]


def pipeline_for(cfg: RunConfig) -> Pipeline:
    """This process's pipeline of ``cfg`` (built at the first call; raises the components' config errors)."""
    return _cached("pipeline", cfg.pipeline, lambda: Pipeline.from_config(cfg.pipeline))


def depth_estimator(model: str, weights: str | None) -> Any:
    """This process's depth component ``model`` with ``weights`` (:func:`byogg.cli.depth_cmd.make_estimator`)."""
    return _cached("depth", (model, weights), lambda: make_estimator(model, Path(weights) if weights else None))


def odometry_components(odo_spec: Any, depth_spec: Any) -> tuple[Any, Any]:
    """This process's odometry and D0 depth components of the two specs (name, params)."""
    regs = registries()
    odo = _cached("odometry", odo_spec, lambda: regs["odometry"].create(odo_spec.name, **dict(odo_spec.params)))
    depth = _cached("odometry-depth", depth_spec,
                    lambda: regs["depth"].create(depth_spec.name, **dict(depth_spec.params)))
    return odo, depth


def pipeline_unit(args: tuple[RunConfig, str, str], root: Path) -> RunQuality:
    """Run sequence ``args[1]`` with config ``args[0]`` into ``root/<args[2]>`` and evaluate it."""
    cfg, seq, name = args
    run_to_dir(seq, root / name, cfg, pipeline=pipeline_for(cfg))
    return evaluate_run(seq, root / name)


def depth_unit(args: tuple[str, str | None, str, tuple[float, float], int, int], root: Path) -> list[dict]:
    """Rows of images ``first .. first + count - 1`` of data set ``args[2]``: the metrics, the predicted valid
    fraction and ``predict_s`` (the estimator's time on that image)."""
    model, weights, data, band, first, count = args
    est = depth_estimator(model, weights)
    seq = open_depth_dataset(data)
    b = DepthBand(*band)
    rows = []
    for i in range(first, first + count):
        img, gt = seq.read(i)  # depth/ is required; sizes checked, errors name the file
        t0 = time.perf_counter()
        pred = est.predict(RgbFrame(image_rgb_u8=img, intrinsics=seq.intrinsics, timestamp_s=0.0, index=i))
        dt = time.perf_counter() - t0
        rows.append({"image": seq.rgb_paths[i].name, **depth_metrics(pred.depth_m, gt, b),
                     "pred_valid_fraction": pred.valid_fraction, "predict_s": dt})
    return rows


def odometry_unit(args: tuple[Any, Any, str], root: Path) -> OdometryTrack:
    """The odometry ``args[0]`` (a component spec: name, params) over sequence ``args[2]`` with D0 from the depth
    component ``args[1]``."""
    odo_spec, depth_spec, path = args
    odo, depth = odometry_components(odo_spec, depth_spec)
    return track_sequence(open_sequence(path), odo, depth)
