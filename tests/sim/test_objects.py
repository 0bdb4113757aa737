"""Procedural objects: closed meshes, real dimensions, the known/unknown split."""

from __future__ import annotations

import numpy as np
import pytest

from byogg.errors import ConfigError
from byogg.sim.objects import (
    CATALOGUE,
    N_PROCEDURAL,
    PAPER_OBJECTS,
    box_mesh,
    make_object,
    object_names,
    procedural_name,
    revolve,
    sweep,
)
from byogg.sim.objects.catalogue import _procedural_info


def _edges_closed(faces: np.ndarray) -> bool:
    """Every undirected edge is used by exactly two faces, in opposite directions (closed, oriented)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    directed = {tuple(x) for x in e.tolist()}
    if len(directed) != len(e):
        return False
    return all((b, a) in directed for a, b in directed)


def _volume(v: np.ndarray, f: np.ndarray) -> float:
    return float(np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6.0)


def _weld(v: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Faces re-indexed on unique positions (uv seams duplicate vertices)."""
    _, inv = np.unique(np.round(v, 9), axis=0, return_inverse=True)
    return inv.reshape(-1)[f]


def test_paper_objects_and_split():
    assert set(PAPER_OBJECTS) == {"mustard_bottle", "baseball", "mug", "small_box", "spray_bottle"}
    assert {n for n in PAPER_OBJECTS if CATALOGUE[n].split == "known"} == {
        "mustard_bottle",
        "baseball",
        "mug",
    }
    assert {n for n in PAPER_OBJECTS if CATALOGUE[n].split == "unknown"} == {"small_box", "spray_bottle"}
    known, unknown = set(object_names("known")), set(object_names("unknown"))
    assert not known & unknown and known | unknown == set(CATALOGUE)
    assert len(CATALOGUE) >= 20
    # every category with several members has members on both sides of the split
    cats = {}
    for info in CATALOGUE.values():
        cats.setdefault(info.category, set()).add(info.split)
    for cat in ("bottle", "ball", "box", "can", "fruit", "tool"):
        assert cats[cat] == {"known", "unknown"}, cat


def test_unknown_split_raises():
    with pytest.raises(ConfigError, match="split"):
        object_names("seen")
    with pytest.raises(ConfigError, match="object"):
        make_object("teapot")


@pytest.mark.parametrize(
    "name, dims_mm, tol_mm",
    [
        ("mustard_bottle", (95, 58, 190), 6),
        ("baseball", (73, 73, 73), 2),
        ("mug", (117, 81, 82), 6),
        ("small_box", (62, 36, 50), 1),
        ("spray_bottle", (100, 56, 250), 15),
        ("soda_can", (66, 66, 122), 2),
        ("banana", (190, 60, 34), 25),
    ],
)
def test_real_dimensions(name, dims_mm, tol_mm):
    o = make_object(name)
    np.testing.assert_allclose(o.dims_m * 1000, dims_mm, atol=tol_mm)
    # object frame: origin at the bounding-box centre
    v = o.vertices_m
    np.testing.assert_allclose(0.5 * (v.min(0) + v.max(0)), 0.0, atol=1e-9)


@pytest.mark.parametrize("name", sorted(CATALOGUE))
def test_parts_are_closed_outward_meshes(name):
    o = make_object(name)
    assert o.parts and o.rest_poses and o.mass_kg > 0
    for p in o.parts:
        m = p.mesh
        assert m.vertices_m.shape[1] == 3 and m.uv.shape == (len(m.vertices_m), 2)
        assert m.faces.min() >= 0 and m.faces.max() < len(m.vertices_m)
        assert np.isfinite(m.vertices_m).all() and np.isfinite(m.uv).all()
        assert p.role in o.materials
        welded = _weld(m.vertices_m, m.faces)
        assert _edges_closed(welded), f"{name}: part is not a closed, consistently oriented surface"
        assert _volume(m.vertices_m, m.faces) > 0, f"{name}: faces point inwards"
    # the aim points lie inside the bounding box
    assert np.all(np.abs(o.grasp_aims_obj) <= o.dims_m / 2 + 1e-9)
    for r in o.rest_poses:
        np.testing.assert_allclose(r.R_table_obj @ r.R_table_obj.T, np.eye(3), atol=1e-9)


def test_primitives_volume():
    b = box_mesh((0.1, 0.2, 0.3))
    assert _volume(b.vertices_m, b.faces) == pytest.approx(0.006, rel=1e-9)
    cyl = revolve(np.array([[0, 0], [0.05, 0], [0.05, 0.1], [0, 0.1]]), n_seg=256)
    assert _volume(cyl.vertices_m, cyl.faces) == pytest.approx(np.pi * 0.05**2 * 0.1, rel=1e-3)
    tube = sweep(np.stack([np.linspace(0, 0.2, 20), np.zeros(20), np.zeros(20)], 1), 0.01, n_seg=64)
    assert _volume(tube.vertices_m, tube.faces) == pytest.approx(np.pi * 0.01**2 * 0.2, rel=0.02)


def test_procedural_objects_are_separate_from_the_catalogue():
    names = object_names("procedural")
    assert len(names) == N_PROCEDURAL and names[0] == procedural_name(0) == "procedural_000"
    assert not set(names) & set(CATALOGUE) and not set(names) & set(object_names("all"))
    assert object_names("known+procedural") == object_names("known") + names
    assert "unknown" not in {make_object(n).split for n in names}  # never in the test split
    with pytest.raises(ConfigError, match="procedural"):
        procedural_name(N_PROCEDURAL)
    for bad in (f"procedural_{N_PROCEDURAL:03d}", "procedural_7", "procedural_x"):
        with pytest.raises(ConfigError, match="object"):
            make_object(bad)


def test_procedural_objects_vary_and_are_deterministic():
    objs = [make_object(n) for n in object_names("procedural")]
    assert {o.category for o in objs} == {"box", "can", "bottle", "ball"}
    dims = np.array([o.dims_m for o in objs])
    assert dims.min() >= 0.015 and dims.max() <= 0.30
    assert len({tuple(np.round(d, 6)) for d in dims}) == len(objs)  # no two alike
    for cat in ("box", "can", "bottle", "ball"):  # sizes spread within a kind, not one size
        h = dims[[o.category == cat for o in objs], 2]
        assert h.max() > 1.8 * h.min(), cat
    # built from the index alone: a fresh build is the same object
    parts, _, _, _, mass = _procedural_info("procedural_005").builder()
    np.testing.assert_allclose(
        np.concatenate([p.mesh.vertices_m for p in parts]).max(0)
        - np.concatenate([p.mesh.vertices_m for p in parts]).min(0),
        objs[5].dims_m,
    )
    assert mass == pytest.approx(objs[5].mass_kg)


@pytest.mark.parametrize("name", ["procedural_000", "procedural_001", "procedural_002", "procedural_003"])
def test_procedural_parts_are_closed_outward_meshes(name):
    o = make_object(name)
    assert o.parts and o.rest_poses and o.mass_kg > 0
    for p in o.parts:
        assert (
            _edges_closed(_weld(p.mesh.vertices_m, p.mesh.faces))
            and _volume(p.mesh.vertices_m, p.mesh.faces) > 0
        )
        assert p.role in o.materials
