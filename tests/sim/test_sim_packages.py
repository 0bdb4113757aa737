"""The sim modules split into packages keep their import paths: every public name of the package is importable."""

from __future__ import annotations

import importlib

import pytest

PACKAGES = {
    "byogg.sim.analytic": ("render", "Scene", "Texture", "make_demo_scene", "cast_ray", "approach_trajectory"),
    "byogg.sim.objects": ("CATALOGUE", "make_object", "object_names", "revolve", "ObjectModel"),
    "byogg.sim.hannes_mjcf": ("HannesMjcfConfig", "SimHannes", "add_hannes", "open_hand_envelope_m", "R_MJCAM_CV"),
    "byogg.sim.approach": ("ApproachConfig", "plan_approach", "look_rotation", "closing_width_m", "PLANNER_VERSION"),
}


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_public_names_importable(package):
    mod = importlib.import_module(package)
    missing = [n for n in mod.__all__ if not hasattr(mod, n)]
    assert not missing, f"{package}.__all__ names missing: {missing}"
    assert set(PACKAGES[package]) <= set(mod.__all__)
