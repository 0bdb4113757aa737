"""``byogg eval ...``: quality against ground truth."""

from __future__ import annotations

import csv
import sys
from dataclasses import replace
from pathlib import Path

import click

from byogg import __version__
from byogg.cli.depth_cmd import model_weights_options
from byogg.cli.eval_units import (
    depth_estimator,
    depth_unit,
    odometry_components,
    odometry_unit,
    pipeline_for,
    pipeline_unit,
)
from byogg.cli.executor_opts import executor_config, executor_options
from byogg.cli.run_cmd import build_run_config, stage_options
from byogg.errors import InputError
from byogg.eval.depth import METRICS, DepthBand, aggregate_metrics
from byogg.eval.odometry import (
    check_ground_truth,
    evaluate_track,
    summarise_odometry,
    table_lines,
    write_tum_pair,
)
from byogg.eval.odometry_plot import plot_odometry
from byogg.eval.pipeline import evaluate_run, summarise
from byogg.io.outputs import AtomicDir, check_out_dir, write_json
from byogg.io.sequence import open_depth_dataset, open_sequence
from byogg.io.toml import write_toml
from byogg.parallel import Unit, marker_exists, run_units
from byogg.run.config import run_config_table

_DEPTH_IMAGES_PER_UNIT = 16  # images of one eval depth unit (a Ray task loads its model once per process)

_workers_option = click.option(
    "--workers", type=click.IntRange(min=1), default=1, show_default=True,
    help="Local processes (1: in this process); with --executor ray and no --ray-address, the local cluster's CPUs.",
)


@click.group("eval")
def eval_group() -> None:
    """Evaluate runs against ground truth."""


def _find_sequences(paths: tuple[Path, ...]) -> list[Path]:
    seqs: list[Path] = []
    for p in paths:
        if (p / "rgb").is_dir():
            seqs.append(p)
        elif p.is_dir():
            found = sorted(q for q in p.iterdir() if (q / "rgb").is_dir())
            if not found:
                raise InputError(f"{p}: neither a sequence (rgb/) nor a folder of sequences")
            seqs.extend(found)
        else:
            raise InputError(f"{p}: no such sequence folder")
    return seqs


@eval_group.command("pipeline")
@click.argument("sequences", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option(
    "--out", required=True, type=click.Path(path_type=Path), help="Folder for the runs and report.json."
)
@stage_options
@_workers_option
@executor_options
def eval_pipeline(
    sequences: tuple[Path, ...],
    out: Path,
    depth: str | None,
    grasps: str | None,
    odometry: str | None,
    config_path: Path | None,
    seed: int | None,
    overrides: tuple[str, ...],
    workers: int,
    executor: str,
    ray_address: str | None,
    ray_data: str,
) -> None:
    """Run every sequence (folders, or folders of sequences, with poses.txt and truth/) and report ATE,
    contact-to-target distance, trigger rate and command limits; OUT/config.toml is the configuration.
    Run folders already in OUT of the same configuration are evaluated again, not run again (resume)."""
    check_out_dir(out)
    ex = executor_config(executor, ray_address, ray_data, workers=workers)
    cfg = build_run_config(config_path, depth, grasps, odometry, seed, overrides=overrides)
    table = run_config_table(cfg)
    seqs = _find_sequences(sequences)
    pipeline_for(cfg)  # bad components or parameters fail here, before any run
    out.mkdir(parents=True, exist_ok=True)
    old = (out / "config.toml").read_bytes() if (out / "config.toml").is_file() else None
    write_toml(out / "config.toml", table, header="byogg eval pipeline configuration (each run's folder holds it too)")
    same = old == (out / "config.toml").read_bytes()
    units = [Unit(key=f"sequence {s.name}", fn=pipeline_unit, args=(cfg, str(s), s.name), marker=s.name) for s in seqs]
    todo = [u for u in units if not (same and marker_exists(out, u) and (out / u.marker / "result.json").is_file())]
    done = run_units(todo, out, ex, progress=sys.stderr.isatty(), desc="sequences", unit="seq", total=len(units),
                     initial=len(units) - len(todo))
    runs = [done[u.key] if u.key in done else evaluate_run(s, out / s.name) for u, s in zip(units, seqs, strict=True)]
    rep = summarise(runs)
    rep["components"] = {k: getattr(cfg.pipeline, k).name for k in ("depth", "grasps", "odometry", "hand")}
    write_json(out / "report.json", rep)
    click.echo(
        f"{'sequence':<28} {'status':<14} {'ATE [mm]':>9} {'contact [mm]':>13} {'grasps':>7} {'on target':>9}"
    )
    for r in runs:
        click.echo(
            f"{Path(r.sequence).name:<28} {r.status:<14} {1e3 * r.ate_m:>9.2f} {1e3 * r.contact_to_target_m:>13.1f} "
            f"{r.n_grasps:>7d} {r.grasps_on_target:>9d}"
        )
    fmt = lambda v, k=1e3: "-" if v is None else f"{k * v:.2f}"  # noqa: E731
    click.echo(
        f"median ATE {fmt(rep['ate_median_m'])} mm (max {fmt(rep['ate_max_m'])} mm); "
        f"contact within {1e3 * rep['contact_tol_m']:.0f} mm: {fmt(rep['contact_within_tol_fraction'], 100)} %; "
        f"trigger fired: {fmt(rep['trigger_fired_fraction'], 100)} %; "
        f"all commands in limits: {rep['all_commands_in_limits']}"
    )
    click.echo(f"report: {out / 'report.json'}")


@eval_group.command("depth")
@model_weights_options
@click.option(
    "--data",
    "data",
    required=True,
    type=click.Path(path_type=Path),
    help="Folder with rgb/, depth/ (uint16 mm) and intrinsics.txt (byogg synth depth-dataset, or a sequence).",
)
@click.option(
    "--out", default=None, type=click.Path(path_type=Path), help="Folder for per_image.csv and metrics.json."
)
@click.option(
    "--band",
    nargs=2,
    type=float,
    default=(0.2, 2.0),
    show_default=True,
    help="Valid ground-truth band MIN MAX [m].",
)
@click.option(
    "--limit", default=0, type=click.IntRange(min=0), help="Evaluate only the first N images (0 = all)."
)
@click.option(
    "--label", default=None, help="Row label of the table (default: the data folder's meta.json split)."
)
@_workers_option
@executor_options
@click.option("--gpus-per-task", type=click.FloatRange(min=0), default=0.0, show_default=True,
              help="ray: GPUs each task reserves (e.g. 1: the model runs on a GPU node).")
def eval_depth(
    model: str,
    weights: Path | None,
    data: Path,
    out: Path | None,
    band: tuple[float, float],
    limit: int,
    label: str | None,
    workers: int,
    executor: str,
    ray_address: str | None,
    ray_data: str,
    gpus_per_task: float,
) -> None:
    """Depth metrics (delta1-3, AbsRel, RMSE, log10; Eigen et al.) of a model on a folder with ground truth."""
    if out is not None:
        check_out_dir(out)
    ex = executor_config(executor, ray_address, ray_data, workers=workers, gpus_per_task=gpus_per_task)
    b = DepthBand(*band)
    seq = open_depth_dataset(data)
    n = min(len(seq), limit) if limit else len(seq)
    est = depth_estimator(model, str(weights) if weights else None)  # bad names or weights fail before any image
    step = _DEPTH_IMAGES_PER_UNIT
    units = [Unit(key=f"images {i}", fn=depth_unit, marker=None, size=min(step, n - i),
                  args=(model, str(weights) if weights else None, str(data), (b.min_m, b.max_m), i, min(step, n - i)))
             for i in range(0, n, step)]
    done = run_units(units, data, ex, progress=sys.stderr.isatty(), desc=f"eval depth ({model})", unit="img")
    rows = [r for u in units for r in done[u.key]]
    times = [r.pop("predict_s") for r in rows]
    agg = aggregate_metrics(rows)
    meta = seq.meta
    row_label = label or (
        f"synthetic ({meta['split']} objects, seed {meta.get('seed')})" if "split" in meta else data.name
    )
    own = getattr(getattr(est, "cfg", None), "weights_path", None)
    report = {
        "model": model,
        "weights": str(weights) if weights else (str(own) if own else None),
        "data": str(data),
        "data_meta": {k: meta.get(k) for k in ("generator", "seed", "n_images", "split") if k in meta},
        "band_m": [b.min_m, b.max_m],
        "metrics": agg,
        "predict_ms_median": 1e3 * float(sorted(times)[len(times) // 2]) if times else None,
    }
    click.echo(
        f"{'Data':<40} {'Model':<12} {'d1 ^':>7} {'d2 ^':>7} {'d3 ^':>7} {'AbsRel v':>9} {'RMSE v':>8} {'log10 v':>8}"
        f" {'gt/pred':>8}"
    )
    click.echo(
        f"{row_label:<40} {model:<12} {agg['delta1']:>7.3f} {agg['delta2']:>7.3f} {agg['delta3']:>7.3f} "
        f"{agg['abs_rel']:>9.3f} {agg['rmse']:>8.3f} {agg['log10']:>8.3f} {agg['scale_ratio']:>8.3f}"
    )
    click.echo(
        f"{agg['n_images']} images, {agg['n_pixels']} pixels with ground truth in {b.min_m:g}-{b.max_m:g} m; RMSE in "
        "metres; gt/pred: the median over the images of each image's median gt / pred (> 1: too near)"
    )
    if out is not None:
        with AtomicDir(out) as tmp:
            with (tmp / "per_image.csv").open("w", newline="") as f:
                wr = csv.DictWriter(f, fieldnames=["image", *METRICS, "n_valid", "pred_valid_fraction"])
                wr.writeheader()
                wr.writerows(rows)
            write_json(tmp / "metrics.json", report)
        click.echo(f"written: {out}/per_image.csv, {out}/metrics.json")


def _sequence_names(seqs: list[Path]) -> list[str]:
    """Each sequence's name in the outputs: its folder's, or ``parent-folder`` where two share a name."""
    names = [p.name for p in seqs]
    names = [f"{p.parent.name}-{n}" if names.count(n) > 1 else n for p, n in zip(seqs, names, strict=True)]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"two sequences are named {dup[0]!r} (folder and parent); give folders with distinct names")
    return names


@eval_group.command("odometry")
@click.argument("sequences", nargs=-1, required=True, type=click.Path(path_type=Path))
@click.option("--odometry", required=True, help="Odometry component (see `byogg list odometry`).")
@click.option("--depth", default=None,
              help="Depth component for D0 on frame 0; default: the config's (sensor: frame 0's recorded depth).")
@click.option("--config", "config_path", default=None, type=click.Path(path_type=Path),
              help="TOML run configuration; its [pipeline.odometry] params (with the same name) and [pipeline.depth].")
@click.option("--set", "overrides", multiple=True, metavar="KEY=VALUE",
              help="Set any key of the configuration, e.g. --set pipeline.depth.params.max_depth_m=4 (repeatable).")
@click.option("--out", default=None, type=click.Path(path_type=Path),
              help="Folder for results.json, config.toml and per sequence estimate.tum, groundtruth.tum, plot.png.")
@click.option("--rpe-delta-s", default=1.0, show_default=True, type=click.FloatRange(min=0, min_open=True),
              help="RPE over frame pairs this many seconds apart.")
@_workers_option
@executor_options
def eval_odometry(
    sequences: tuple[Path, ...],
    odometry: str,
    depth: str | None,
    config_path: Path | None,
    overrides: tuple[str, ...],
    out: Path | None,
    rpe_delta_s: float,
    workers: int,
    executor: str,
    ray_address: str | None,
    ray_data: str,
) -> None:
    """Run an odometry over every frame of each sequence (folders, or folders of sequences, with poses.txt)
    from frame 0 and report ATE (no, SE(3), Sim(3) alignment), RPE per second, frames tracked and ms per frame."""
    if out is not None:
        check_out_dir(out)
    ex = executor_config(executor, ray_address, ray_data, workers=workers)
    cfg = build_run_config(config_path, depth, None, odometry, None, overrides=overrides)
    table = run_config_table(cfg)  # every component's config checked before any work
    seqs = _find_sequences(sequences)
    names = _sequence_names(seqs)
    opened = []
    for path in seqs:  # every folder checked before any work
        seq = open_sequence(path)
        check_ground_truth(seq)
        if cfg.pipeline.depth.name == "sensor" and not seq.has_depth:
            raise InputError(f"{path}: the 'sensor' depth needs depth/ for D0; choose another with --depth")
        opened.append(seq)
    odo_spec, depth_spec = cfg.pipeline.odometry, cfg.pipeline.depth
    odometry_components(odo_spec, depth_spec)  # bad parameters fail before any work
    units = [Unit(key=f"sequence {name}", fn=odometry_unit, args=(odo_spec, depth_spec, str(seq.root)), marker=None)
             for name, seq in zip(names, opened, strict=True)]
    done = run_units(units, out or Path("."), ex, progress=sys.stderr.isatty() and len(units) > 1, desc="sequences",
                     unit="seq")
    tracks = [replace(done[u.key], name=name) for u, name in zip(units, names, strict=True)]
    reports = [evaluate_track(track, rpe_delta_s=rpe_delta_s) for track in tracks]
    overall = summarise_odometry(reports, [t.update_ms for t in tracks])
    for line in table_lines(reports, overall):
        click.echo(line)
    if out is None:
        return
    results = {
        "byogg_version": __version__,
        "odometry": {"name": odo_spec.name, "params": table["pipeline"]["odometry"].get("params", {})},
        "depth": {"name": depth_spec.name, "params": table["pipeline"]["depth"].get("params", {})},
        "rpe_delta_s": rpe_delta_s,
        "overall": overall,
        "sequences": [dict(r.to_dict(), path=str(s.root)) for r, s in zip(reports, opened, strict=True)],
    }
    with AtomicDir(out) as tmp:
        write_toml(tmp / "config.toml", table, header="byogg eval odometry configuration ([pipeline.odometry], "
                   "[pipeline.depth] are the ones used)")
        write_json(tmp / "results.json", results)
        for track, rep in zip(tracks, reports, strict=True):
            (tmp / track.name).mkdir()
            write_tum_pair(tmp / track.name, track)
            plot_odometry(tmp / track.name / "plot.png", track, rep)
    click.echo(f"written: {out}/results.json, config.toml, <sequence>/estimate.tum, groundtruth.tum, plot.png")
