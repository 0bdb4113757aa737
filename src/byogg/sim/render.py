"""Offscreen MuJoCo rendering with exact pinhole intrinsics: RGB, z-depth, object ids.

Conventions:

* Camera poses are OpenCV camera frames (x right, y down, z forward) given as
  ``T_mj_cam`` (camera-to-MuJoCo-world, 4x4). MuJoCo cameras look along their -z with y up,
  so the MuJoCo camera frame is the OpenCV one rotated by pi about x.
* Intrinsics: MuJoCo >= 3 cameras take ``sensorsize`` + ``focalpixel`` + ``principalpixel``
  (the field of view follows from them, ``fovy`` is ignored). Measured on MuJoCo 4.0.1
  (and checked by ``tests/sim/test_render.py``): the principal point lands on OpenCV pixel
  ``((W - 1) / 2 - ppx, (H - 1) / 2 - ppy)``, so ``principalpixel = ((W-1)/2 - cx, (H-1)/2 - cy)``.
* Depth is z-depth in metres (distance along the optical axis, not along the ray): MuJoCo's
  depth buffer (reversed z) is linearised with the near/far planes; pixels with no surface
  get 0. ``max_depth_m`` (default 3 m) also maps farther surfaces to 0.
* Labels: (H, W) int32 object ids from the scene's ``geom_label`` (0 = not an object).

Rendering uses ``MUJOCO_GL`` (set to ``egl`` by default in this package): EGL with Mesa's
llvmpipe works on machines without a GPU.
"""

from __future__ import annotations

import atexit
import logging
import os
import threading
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from byogg.errors import ConfigError, require_package
from byogg.geometry.camera import Intrinsics
from byogg.validate import check_positive

os.environ.setdefault("MUJOCO_GL", "egl")

__all__ = ["RenderOutput", "SceneRenderer", "camera_intrinsic_attributes", "R_MJCAM_CV"]

log = logging.getLogger(__name__)

F64 = NDArray[np.float64]

#: rotation from the OpenCV camera frame to MuJoCo's camera frame (and back): diag(1, -1, -1)
R_MJCAM_CV = np.diag([1.0, -1.0, -1.0])

_SENSOR_PX_M = 1e-5  # nominal pixel pitch used for MuJoCo's sensorsize (only ratios matter)


def camera_intrinsic_attributes(K: Intrinsics) -> dict:
    """MjSpec camera attributes that make MuJoCo render exactly with ``K``.

    Returns:
        ``{"sensor_size": [w, h], "focal_pixel": [fx, fy], "principal_pixel": [ppx, ppy], "resolution": [W, H]}``.
    """
    W, H = K.width_px, K.height_px
    return {
        "sensor_size": [W * _SENSOR_PX_M, H * _SENSOR_PX_M],
        "focal_pixel": [float(K.fx), float(K.fy)],
        "principal_pixel": [(W - 1) / 2.0 - float(K.cx), (H - 1) / 2.0 - float(K.cy)],
        "resolution": [W, H],
    }


@dataclass(frozen=True)
class RenderOutput:
    """One rendered view.

    Attributes:
        rgb: (H, W, 3) uint8 or None.
        depth_m: (H, W) float32 z-depth in metres, 0 = no surface or beyond ``max_depth_m``; or None.
        labels: (H, W) int32 object ids (0 = not an object) or None.
        geom_ids: (H, W) int32 MuJoCo geom id per pixel (-1 = none) when asked for, else None.
    """

    rgb: NDArray[np.uint8] | None
    depth_m: NDArray[np.float32] | None
    labels: NDArray[np.int32] | None
    geom_ids: NDArray[np.int32] | None = None


_GL = threading.local()  # .ctx: this thread's GL context
_AT_EXIT = {"freed": False}  # the main thread's context was freed at exit: renderers no longer touch GL


def _gl_context(width: int, height: int):
    """One GL context per thread, reused by every renderer of that thread (contexts are slow to make).

    A context can be current in one thread only: a renderer made in a session's thread while the main
    thread holds its own context gets a context of its own (EGL would refuse to share one). A renderer is
    used from the thread that made it (docs/live.md: the sim camera's calls come from one thread).
    """
    # imported here: mujoco is the optional ``sim`` extra (this module imports without it)
    from mujoco.rendering.classic import gl_context

    ctx = getattr(_GL, "ctx", None)
    if ctx is None:
        ctx = _GL.ctx = gl_context.GLContext(max(width, 64), max(height, 64))
        if threading.current_thread() is threading.main_thread():
            atexit.register(_free_gl)
    ctx.make_current()
    return ctx


def _free_gl() -> None:
    _AT_EXIT["freed"] = True
    ctx = getattr(_GL, "ctx", None)
    _GL.ctx = None
    if ctx is not None:
        try:
            ctx.free()
        except Exception:  # pragma: no cover - interpreter shutdown
            pass


class SceneRenderer:
    """Renders a compiled scene from arbitrary OpenCV camera poses.

    Args:
        scene: a :class:`byogg.sim.scene.Scene` (its model carries the camera with the intrinsics).
        intrinsics: the image size and K; must be the K the scene's camera was built with.
        max_depth_m: depth beyond this is written as 0.

    Call :meth:`close` (or use ``with``) to free the GL resources.

    Example:
        >>> # with SceneRenderer(scene, K) as r:
        >>> #     out = r.render(T_mj_cam)
    """

    def __init__(self, scene, intrinsics: Intrinsics, *, max_depth_m: float = 3.0) -> None:
        mj = require_package("mujoco", "sim")
        self._mj = mj
        check_positive("max_depth_m", max_depth_m)
        self.scene = scene
        self.model = scene.model
        self.data = scene.data
        self.K = intrinsics
        self.max_depth_m = float(max_depth_m)
        W, H = intrinsics.width_px, intrinsics.height_px
        if W > self.model.vis.global_.offwidth or H > self.model.vis.global_.offheight:
            raise ConfigError(
                f"renderer: image {W}x{H} is larger than the scene's offscreen buffer "
                f"{self.model.vis.global_.offwidth}x{self.model.vis.global_.offheight}; build the scene with size_wh"
            )
        cam_K = self.model.cam_intrinsic[scene.camera_id]
        sensor = self.model.cam_sensorsize[scene.camera_id]
        fx_model = cam_K[0] / sensor[0] * W
        if abs(fx_model - intrinsics.fx) > 1e-3 * intrinsics.fx:
            raise ConfigError(f"renderer: the scene camera has fx={fx_model:.2f} but intrinsics say fx={intrinsics.fx:.2f}")
        self._ctx = _gl_context(W, H)
        self._scn = mj.MjvScene(self.model, maxgeom=max(1000, 2 * self.model.ngeom + 100))
        self._opt = mj.MjvOption()
        self._cam = mj.MjvCamera()
        self._cam.type = mj.mjtCamera.mjCAMERA_FIXED
        self._cam.fixedcamid = scene.camera_id
        self._con = mj.MjrContext(self.model, mj.mjtFontScale.mjFONTSCALE_100.value)
        mj.mjr_setBuffer(mj.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)
        self._con.readDepthMap = mj.mjtDepthMap.mjDEPTH_ZEROFAR
        self._rect = mj.MjrRect(0, 0, W, H)
        self._rgb = np.empty((H, W, 3), np.uint8)
        self._seg = np.empty((H, W, 3), np.uint8)
        self._depth = np.empty((H, W), np.float32)
        ext = self.model.stat.extent
        self._near = float(np.float32(self.model.vis.map.znear * ext))
        self._far = float(np.float32(self.model.vis.map.zfar * ext))
        self._geom_label = np.asarray(scene.geom_label, np.int32)

    # ---- camera
    def set_camera(self, T_mj_cam: F64) -> None:
        """Place the eye camera at an OpenCV camera pose ``T_mj_cam`` (4, 4), MuJoCo world frame."""
        T = np.asarray(T_mj_cam, dtype=np.float64)
        cid = self.scene.camera_id
        self.data.cam_xpos[cid] = T[:3, 3]
        self.data.cam_xmat[cid] = (T[:3, :3] @ R_MJCAM_CV).ravel()

    def _update(self, groups: tuple[int, ...] | None) -> None:
        mj = self._mj
        if groups is not None:
            self._opt.geomgroup[:] = 0
            for g in groups:
                self._opt.geomgroup[g] = 1
        else:
            self._opt.geomgroup[:] = 1
        mj.mjv_updateScene(self.model, self.data, self._opt, None, self._cam, mj.mjtCatBit.mjCAT_ALL.value, self._scn)

    def _linearise(self, raw: NDArray[np.float32]) -> NDArray[np.float32]:
        # reversed-z perspective depth buffer -> z-depth, the mapping of mujoco's own Renderer:
        # z = d / (raw + c) with c = n / (f - n), d = f n / (f - n); float32 is enough here (raw >= n / f).
        zf, zn = self._far, self._near
        c = np.float32(zn / (zf - zn))
        d = np.float32(zf * zn / (zf - zn))
        with np.errstate(divide="ignore", invalid="ignore"):
            z = d / (raw + c)
        z[(raw <= 0.0) | (z > self.max_depth_m)] = 0.0
        return z

    # ---- rendering
    def render(self, T_mj_cam: F64 | None = None, *, rgb: bool = True, depth: bool = True, labels: bool = True,
               geom_ids: bool = False, groups: tuple[int, ...] | None = None) -> RenderOutput:
        """Render the scene from ``T_mj_cam`` (or the last pose set).

        Args:
            T_mj_cam: (4, 4) OpenCV camera pose in the MuJoCo world, or None to keep the current one.
            rgb: render the colour image.
            depth: read the z-depth (from the same pass as the colour image).
            labels: render object ids (a second, flat-shaded pass).
            geom_ids: also return per-pixel geom ids (needs ``labels``).
            groups: geom groups to draw (None: all), e.g. only the target's group for occlusion checks.

        Returns:
            A :class:`RenderOutput`; arrays are new (safe to keep).
        """
        mj = self._mj
        if self._con is None:
            raise RuntimeError("SceneRenderer.render: the renderer is closed")
        if T_mj_cam is not None:
            self.set_camera(T_mj_cam)
        self._ctx.make_current()
        mj.mjr_setBuffer(mj.mjtFramebuffer.mjFB_OFFSCREEN.value, self._con)  # several renderers may share the GL context
        self._update(groups)
        out_rgb = out_depth = out_labels = out_geoms = None
        if rgb or depth:
            mj.mjr_render(self._rect, self._scn, self._con)
            mj.mjr_readPixels(self._rgb if rgb else None, self._depth if depth else None, self._rect, self._con)
            if rgb:
                out_rgb = np.ascontiguousarray(self._rgb[::-1])
            if depth:
                out_depth = np.ascontiguousarray(self._linearise(self._depth)[::-1])
        if labels or geom_ids:
            flags = self._scn.flags
            old_seg, old_id = flags[mj.mjtRndFlag.mjRND_SEGMENT], flags[mj.mjtRndFlag.mjRND_IDCOLOR]
            flags[mj.mjtRndFlag.mjRND_SEGMENT] = 1
            flags[mj.mjtRndFlag.mjRND_IDCOLOR] = 1
            try:
                mj.mjr_render(self._rect, self._scn, self._con)
                mj.mjr_readPixels(self._seg, None, self._rect, self._con)
            finally:
                flags[mj.mjtRndFlag.mjRND_SEGMENT] = old_seg
                flags[mj.mjtRndFlag.mjRND_IDCOLOR] = old_id
            seg = self._seg[::-1]
            # segid = scene geom index + 1 (0 = background); scenes have far fewer than 65536 geoms
            segid = seg[..., 0].astype(np.int32) | (seg[..., 1].astype(np.int32) << 8)
            n = self._scn.ngeom
            lut_geom = np.full(n + 2, -1, np.int32)
            for i in range(n):
                g = self._scn.geoms[i]
                if g.segid >= 0 and g.objtype == mj.mjtObj.mjOBJ_GEOM:
                    lut_geom[g.segid + 1] = g.objid
            np.minimum(segid, n + 1, out=segid)
            if labels:
                lut_label = np.where(lut_geom >= 0, self._geom_label[np.maximum(lut_geom, 0)], 0).astype(np.int32)
                out_labels = lut_label[segid]
            if geom_ids:
                out_geoms = lut_geom[segid]
        return RenderOutput(rgb=out_rgb, depth_m=out_depth, labels=out_labels, geom_ids=out_geoms)

    def close(self) -> None:
        """Free the MuJoCo render context (the thread's GL context stays for the next renderer)."""
        if self._con is not None:
            self._ctx.make_current()
            self._con.free()
            self._con = None

    def __enter__(self) -> SceneRenderer:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            if getattr(self, "_con", None) is not None and not _AT_EXIT["freed"]:
                self.close()
        except Exception:
            pass
