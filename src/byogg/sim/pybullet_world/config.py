"""What the pybullet world and its approach sequences look like (units in the field names: metres, degrees, px).

Frames: the pybullet world has z up, the floor at z = 0, the table centred on the z axis, the
user on the -y side reaching towards +y (the same layout as the MuJoCo world, so the reach
planner's azimuths mean the same); files never see it (sequences are written in the camera
frame of frame 0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from byogg.errors import ConfigError
from byogg.geometry.camera import Intrinsics
from byogg.sim.approach import ApproachConfig
from byogg.sim.camera_effects import CameraEffectsConfig
from byogg.sim.pybullet_world.catalogue import object_names, spec_for
from byogg.sim.pybullet_world.textures import STRUCTURE_KINDS
from byogg.sim.sequences import resolve_intrinsics
from byogg.validate import (
    check_int,
    check_one_of,
    check_pair,
    check_positive,
    check_range,
    check_unit_interval,
    fail,
)

__all__ = ["WorldConfig", "BulletSequenceConfig", "bullet_config"]


@dataclass(frozen=True)
class WorldConfig:
    """A tabletop of the pybullet world.

    Attributes:
        n_objects_min: fewest objects on the table (target included).
        n_objects_max: most objects on the table (target included).
        targets: catalogue names the target is drawn from (empty: a named object with probability
            ``p_named_target``, else a blob).
        objects: catalogue names the other objects are drawn from (empty: named objects and blobs, half each).
        p_named_target: probability of a named target when ``targets`` is empty.
        p_upright: probability that an object is dropped standing upright (else in a random orientation).
        table_size_x_m: range of the table width (along x).
        table_size_y_m: range of the table depth (along y).
        table_height_m: range of the table-top height.
        table_tile_m: range of the side of one repetition of the table's texture.
        table_kinds: texture kinds of the table top and their weights (``textures.STRUCTURE_KINDS``).
        target_y_from_front_m: range of the target's distance from the table's front edge.
        clutter_radius_m: other objects are placed within this distance of the target.
        min_gap_m: least gap between the bounding circles of two placed objects.
        texture_px: side of object textures (the target gets twice this).
        structure_texture_px: side of table, floor and wall textures.
        p_plain_object: probability that an object without its own texture is plain (a single colour).
        p_own_texture: probability that an object that has its own pybullet texture keeps it.
        light_elevation_deg: range of the light's elevation above the horizon.
        ambient: range of TinyRenderer's ambient coefficient.
        diffuse: range of its diffuse coefficient.
        specular: range of its specular coefficient.
        p_shadow: probability of cast shadows.
        near_m: near clipping plane (the camera ends 1-3 cm from the target).
        far_m: far clipping plane.
        settle_time_s: most simulated time for the objects to settle.
        settle_speed_mps: objects count as settled below this speed.
        max_penetration_m: deepest contact accepted after settling.
        max_tries: scene draws before giving up.
    """

    n_objects_min: int = 1
    n_objects_max: int = 4
    targets: tuple[str, ...] = ()
    objects: tuple[str, ...] = ()
    p_named_target: float = 0.6
    p_upright: float = 0.7
    table_size_x_m: tuple[float, float] = (0.8, 1.8)
    table_size_y_m: tuple[float, float] = (0.55, 1.1)
    table_height_m: tuple[float, float] = (0.66, 0.9)
    table_tile_m: tuple[float, float] = (0.12, 0.7)
    table_kinds: tuple[tuple[str, float], ...] = tuple(STRUCTURE_KINDS.items())
    target_y_from_front_m: tuple[float, float] = (0.16, 0.34)
    clutter_radius_m: float = 0.25
    min_gap_m: float = 0.01
    texture_px: int = 256
    structure_texture_px: int = 512
    p_plain_object: float = 0.3
    p_own_texture: float = 0.7
    light_elevation_deg: tuple[float, float] = (30.0, 85.0)
    ambient: tuple[float, float] = (0.35, 0.7)
    diffuse: tuple[float, float] = (0.3, 0.7)
    specular: tuple[float, float] = (0.0, 0.3)
    p_shadow: float = 0.7
    near_m: float = 0.004
    far_m: float = 8.0
    settle_time_s: float = 2.0
    settle_speed_mps: float = 0.004
    max_penetration_m: float = 0.004
    max_tries: int = 8

    def __post_init__(self) -> None:
        check_int("n_objects_min", self.n_objects_min, min_value=1, max_value=12)
        check_int("n_objects_max", self.n_objects_max, min_value=self.n_objects_min, max_value=12)
        for n in self.targets + self.objects:
            spec_for(n)  # a one-line error for a name not in the catalogue
        for name in ("p_named_target", "p_upright", "p_plain_object", "p_own_texture", "p_shadow"):
            check_unit_interval(name, getattr(self, name))
        for name in ("table_size_x_m", "table_size_y_m", "table_height_m", "table_tile_m", "target_y_from_front_m"):
            check_pair(name, getattr(self, name), lo=0.0)
            check_positive(f"{name}[0]", getattr(self, name)[0])
        for name in ("ambient", "diffuse", "specular"):
            check_pair(name, getattr(self, name), lo=0.0)
        check_pair("light_elevation_deg", self.light_elevation_deg, lo=0.0)
        check_range("light_elevation_deg[1]", self.light_elevation_deg[1], 0.0, 90.0, unit="deg")
        if not self.table_kinds or any(w < 0 for _, w in self.table_kinds) or sum(w for _, w in self.table_kinds) <= 0:
            fail("table_kinds", "(kind, weight) pairs with positive total weight", self.table_kinds)
        for k, _ in self.table_kinds:
            check_one_of("table_kinds", k, tuple(STRUCTURE_KINDS))
        check_positive("clutter_radius_m", self.clutter_radius_m)
        check_positive("min_gap_m", self.min_gap_m, allow_zero=True)
        check_int("texture_px", self.texture_px, min_value=16)
        check_int("structure_texture_px", self.structure_texture_px, min_value=16)
        check_positive("near_m", self.near_m)
        if not self.far_m > self.near_m:
            fail("far_m", f"> near_m ({self.near_m})", self.far_m)
        for name in ("settle_time_s", "settle_speed_mps", "max_penetration_m"):
            check_positive(name, getattr(self, name))
        check_int("max_tries", self.max_tries, min_value=1)


@dataclass(frozen=True)
class BulletSequenceConfig:
    """What an approach sequence rendered by pybullet looks like.

    Attributes:
        camera: ``"hannes"``, ``"d435"`` or an intrinsics file (:func:`byogg.sim.sequences.resolve_intrinsics`).
        width_px: image width (None: the camera's own).
        height_px: image height (None: the camera's own).
        world: the tabletop.
        approach: the simulated user (the reach planner of :mod:`byogg.sim.approach`; its own occlusion check,
            written for MuJoCo scenes, is replaced by the one of this package: ``max_target_occluded`` applies).
        max_depth_m: depth farther than this is written as 0.
        min_target_area: least fraction of frame 0 covered by the target.
        max_centre_offset: largest distance of the target's centroid from the image centre in frame 0, as a
            fraction of the image size.
        max_tries: scenes tried (each with several reaches) before giving up.
        image_format: ``"png"`` or ``"jpg"`` for rgb/.
        camera_effects: a real camera's effects on rgb/ (:mod:`byogg.sim.camera_effects`, drawn per sequence;
            None: the sharp render); depth/ and truth/ stay the clean render.
    """

    camera: str = "hannes"
    width_px: int | None = None
    height_px: int | None = None
    world: WorldConfig = field(default_factory=WorldConfig)
    approach: ApproachConfig = field(default_factory=lambda: ApproachConfig(start_distance_m=(0.35, 0.6)))
    max_depth_m: float = 3.0
    min_target_area: float = 0.004
    max_centre_offset: float = 0.25
    max_tries: int = 6
    image_format: str = "png"
    camera_effects: CameraEffectsConfig | None = None

    def __post_init__(self) -> None:
        if self.camera_effects is not None and not isinstance(self.camera_effects, CameraEffectsConfig):
            raise ConfigError(f"camera_effects: expected a CameraEffectsConfig or None, got "
                              f"{type(self.camera_effects).__name__}")
        if (self.width_px is None) != (self.height_px is None):
            fail("width_px/height_px", "both or neither", (self.width_px, self.height_px))
        if self.width_px is not None:
            check_int("width_px", self.width_px, min_value=16)
            check_int("height_px", self.height_px, min_value=16)
        check_positive("max_depth_m", self.max_depth_m)
        check_range("min_target_area", self.min_target_area, 0.0, 1.0, hi_open=True)
        check_range("max_centre_offset", self.max_centre_offset, 0.0, 1.0, lo_open=True)
        check_int("max_tries", self.max_tries, min_value=1)
        check_one_of("image_format", self.image_format, ("png", "jpg"))

    def intrinsics(self) -> Intrinsics:
        return resolve_intrinsics(self.camera, self.width_px, self.height_px)


def bullet_config(*, camera: str = "hannes", width_px: int | None = None, height_px: int | None = None,
                  objects: tuple[str, ...] = (), max_objects: int = 4, image_format: str = "png",
                  camera_effects: CameraEffectsConfig | None = None) -> BulletSequenceConfig:
    """The config of ``byogg synth sequences --renderer pybullet``.

    Args:
        camera: ``"hannes"``, ``"d435"`` or an intrinsics file.
        width_px: image width (with ``height_px``; None: the camera's own).
        height_px: image height.
        objects: target names from this world's catalogue, or one of ``"named"`` / ``"blobs"`` / ``"all"``
            (empty: named objects and blobs, :class:`WorldConfig`'s rule).
        max_objects: most objects on the table; this world puts at most 4 there.
        image_format: ``"png"`` or ``"jpg"``.
        camera_effects: the camera's effects on rgb/ (None: none).

    Raises:
        ConfigError: a name not in the catalogue, or a bad camera.
    """
    targets = tuple(objects)
    if len(targets) == 1 and targets[0] in ("named", "blobs", "all"):
        targets = object_names(targets[0])
    n_max = min(int(max_objects), 4)
    world = WorldConfig(targets=targets, n_objects_max=n_max, n_objects_min=min(WorldConfig.n_objects_min, n_max))
    cfg = BulletSequenceConfig(camera=camera, width_px=width_px, height_px=height_px, world=world,
                               image_format=image_format, camera_effects=camera_effects)
    cfg.intrinsics()  # fail early on a bad camera
    return cfg
