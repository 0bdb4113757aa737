"""``byogg eval ...``: quality against ground truth."""

from __future__ import annotations

import csv
import sys
import time
from dataclasses import replace
from pathlib import Path

import click
from tqdm import tqdm

from byogg import __version__
from byogg.cli.depth_cmd import make_estimator, model_weights_options
from byogg.cli.run_cmd import build_run_config, stage_options
from byogg.components import registries
from byogg.errors import InputError
from byogg.eval.depth import METRICS, DepthBand, aggregate_metrics, depth_metrics
from byogg.eval.odometry import (
    check_ground_truth,
    evaluate_track,
    summarise_odometry,
    table_lines,
    track_sequence,
    write_tum_pair,
)
from byogg.eval.odometry_plot import plot_odometry
from byogg.eval.pipeline import evaluate_run, summarise
from byogg.io.outputs import AtomicDir, check_out_dir, write_json
from byogg.io.sequence import open_depth_dataset, open_sequence
from byogg.io.toml import write_toml
from byogg.pipeline import Pipeline
from byogg.run.config import run_config_table
from byogg.run.replay import run_to_dir
from byogg.types import RgbFrame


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
def eval_pipeline(
    sequences: tuple[Path, ...],
    out: Path,
    depth: str | None,
    grasps: str | None,
    odometry: str | None,
    config_path: Path | None,
    seed: int | None,
    overrides: tuple[str, ...],
) -> None:
    """Run every sequence (folders, or folders of sequences, with poses.txt and truth/) and report ATE,
    contact-to-target distance, trigger rate and command limits; OUT/config.toml is the configuration."""
    check_out_dir(out)
    cfg = build_run_config(config_path, depth, grasps, odometry, seed, overrides=overrides)
    table = run_config_table(cfg)
    seqs = _find_sequences(sequences)
    pipeline = Pipeline.from_config(cfg.pipeline)
    out.mkdir(parents=True, exist_ok=True)
    write_toml(out / "config.toml", table, header="byogg eval pipeline configuration (each run's folder holds it too)")
    runs = []
    for s in tqdm(seqs, desc="sequences", disable=not sys.stderr.isatty()):
        run_dir = out / s.name
        run_to_dir(s, run_dir, cfg, pipeline=pipeline)
        runs.append(evaluate_run(s, run_dir))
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
def eval_depth(
    model: str,
    weights: Path | None,
    data: Path,
    out: Path | None,
    band: tuple[float, float],
    limit: int,
    label: str | None,
) -> None:
    """Depth metrics (delta1-3, AbsRel, RMSE, log10; Eigen et al.) of a model on a folder with ground truth."""
    if out is not None:
        check_out_dir(out)
    b = DepthBand(*band)
    seq = open_depth_dataset(data)
    n = min(len(seq), limit) if limit else len(seq)
    K = seq.intrinsics
    est = make_estimator(model, weights)
    rows, times = [], []
    for i in tqdm(range(n), desc=f"eval depth ({model})", unit="img", disable=not sys.stderr.isatty()):
        img, gt = seq.read(i)  # depth/ is required; sizes checked, errors name the file
        t0 = time.perf_counter()
        pred = est.predict(RgbFrame(image_rgb_u8=img, intrinsics=K, timestamp_s=0.0, index=i))
        times.append(time.perf_counter() - t0)
        rows.append(
            {
                "image": seq.rgb_paths[i].name,
                **depth_metrics(pred.depth_m, gt, b),
                "pred_valid_fraction": pred.valid_fraction,
            }
        )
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
def eval_odometry(
    sequences: tuple[Path, ...],
    odometry: str,
    depth: str | None,
    config_path: Path | None,
    overrides: tuple[str, ...],
    out: Path | None,
    rpe_delta_s: float,
) -> None:
    """Run an odometry over every frame of each sequence (folders, or folders of sequences, with poses.txt)
    from frame 0 and report ATE (no, SE(3), Sim(3) alignment), RPE per second, frames tracked and ms per frame."""
    if out is not None:
        check_out_dir(out)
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
    regs = registries()
    odo_spec, depth_spec = cfg.pipeline.odometry, cfg.pipeline.depth
    odo = regs["odometry"].create(odo_spec.name, **dict(odo_spec.params))
    depth_est = regs["depth"].create(depth_spec.name, **dict(depth_spec.params))
    tracks, reports = [], []
    for seq in tqdm(opened, desc="sequences", disable=not sys.stderr.isatty() or len(opened) < 2):
        with tqdm(desc=seq.root.name, unit="fr", disable=not sys.stderr.isatty(), leave=False) as bar:
            def progress(k: int, n: int, bar: tqdm = bar) -> None:
                bar.total = n
                bar.update(k - bar.n)

            track = replace(track_sequence(seq, odo, depth_est, progress=progress), name=names[len(tracks)])
        tracks.append(track)
        reports.append(evaluate_track(track, rpe_delta_s=rpe_delta_s))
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
