"""The simulated hand at run time: commands to actuator targets, rate limits, the forearm, camera and contacts.

:class:`SimHannes` maps :class:`~byogg.types.HandCommand` to actuator targets through the Hannes
model (every target clamped to the joint limits), rate-limits the wrist and fingers, moves the
forearm, reads the camera pose and the hand-object contacts. It satisfies the controller's
``HandActuator`` protocol (``send``, ``close_fingers``, ``go_home``). Frames: the MuJoCo world
("mj", z up); camera poses are OpenCV frames; metres, radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from byogg.geometry.se3 import inverse, make_T
from byogg.hand.hannes import HannesHand
from byogg.sim.hannes_mjcf.config import PREFIX, HannesMjcfConfig
from byogg.sim.mjspec import load_mujoco, quat_wxyz
from byogg.sim.render import R_MJCAM_CV
from byogg.types import HandCommand
from byogg.validate import check_one_of

__all__ = ["SimHannes", "ContactSummary"]

F64 = NDArray[np.float64]


@dataclass
class _Ramp:
    target: float
    ctrl: float
    speed_rad_s: float

    def advance(self, dt: float) -> float:
        d = self.target - self.ctrl
        step = self.speed_rad_s * dt
        self.ctrl = self.target if abs(d) <= step else self.ctrl + math.copysign(step, d)
        return self.ctrl


@dataclass
class ContactSummary:
    """Contacts between the hand and one body: total normal force (N), whether a finger or the thumb (not
    only the palm) touches it, the names of the hand geoms touched."""

    normal_force_n: float = 0.0
    finger_or_thumb: bool = False
    geoms: set[str] = field(default_factory=set)


class SimHannes:
    """Runtime of the simulated hand in a compiled model (wrist, fingers, thumb, forearm, camera).

    Args:
        model: the compiled ``MjModel`` (built with :func:`add_hannes`).
        data: its ``MjData``.
        hand: the Hannes model (limits, command maps); the same one the pipeline maps grasps with.
        cfg: the simulated hand's parameters.
    """

    def __init__(self, model, data, hand: HannesHand, cfg: HannesMjcfConfig) -> None:
        mj = load_mujoco()
        self._mj = mj
        self.model, self.data, self.hand, self.cfg = model, data, hand, cfg
        P = PREFIX
        self.mocap_id = int(model.body_mocapid[model.body(P + "forearm_target").id])
        fj = int(model.joint(P + "forearm_free").id)
        self._free_q = int(model.jnt_qposadr[fj])
        self._free_v = int(model.jnt_dofadr[fj])
        self.cam_id = int(model.camera(P + "palm_cam").id)
        self.site_id = int(model.site(P + "grasp_centre").id)
        joints = ["wps", "wfe", "thumb_rot"] + [f"mcp{i}" for i in range(4)] + [f"pip{i}" for i in range(4)]
        self.j = {n: int(model.joint(P + n).id) for n in joints}
        self.qadr = {n: int(model.jnt_qposadr[j]) for n, j in self.j.items()}
        self.dadr = {n: int(model.jnt_dofadr[j]) for n, j in self.j.items()}
        self.act = {n: int(model.actuator(P + "act_" + n).id) for n in ("wps", "wfe", "fingers", "thumb_rot")}
        self.hand_body_ids = {int(b) for b in range(model.nbody) if model.body(b).name.startswith(P)}
        self.geom_ids = np.array(
            [
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] in self.hand_body_ids and model.geom_contype[g] != 0
            ],
            dtype=np.int32,
        )
        self._geom_is_hand = np.zeros(model.ngeom, bool)
        self._geom_is_hand[self.geom_ids] = True
        names = {g: model.geom(g).name for g in self.geom_ids}
        self._geom_is_palm = {g: n.endswith("palm") for g, n in names.items()}
        self.q_lim = np.radians(np.array([hand.config.wps_limits_deg, hand.config.wfe_limits_deg]))
        c = hand.config
        self._fing_lim = c.fingers_cmd_limits
        w = math.radians(cfg.wrist_speed_dps)
        f = math.radians(cfg.finger_speed_dps)
        q_home = np.radians([c.home_wps_deg, c.home_wfe_deg])
        self._ramps = {
            "wps": _Ramp(q_home[0], q_home[0], w),
            "wfe": _Ramp(q_home[1], q_home[1], w),
            "fingers": _Ramp(
                self.finger_angle_rad(c.home_fingers_cmd), self.finger_angle_rad(c.home_fingers_cmd), f
            ),
            "thumb_rot": _Ramp(
                self.thumb_angle_rad(cfg.home_thumb), self.thumb_angle_rad(cfg.home_thumb), 2 * f
            ),
        }
        self.thumb = cfg.home_thumb
        self.fingers_cmd = int(c.home_fingers_cmd)
        self.log: list[tuple[str, dict]] = []
        self.reset_joints()

    # ------------------------------------------------------------------ mapping
    def is_hand_geom(self, geom_id: int) -> bool:
        """Whether MuJoCo geom ``geom_id`` belongs to the hand (palm, fingers, thumb)."""
        return bool(self._geom_is_hand[geom_id])

    def finger_angle_rad(self, fingers_cmd: float) -> float:
        """MCP angle (rad) of a finger command (clamped into ``fingers_cmd_limits`` first; piecewise linear
        through ``finger_knots``)."""
        lo, hi = self._fing_lim
        c = min(max(float(fingers_cmd), lo), hi)
        xs = [lo] + [k for k, _ in self.cfg.finger_knots] + [hi]
        ys = [self.cfg.finger_open_deg] + [a for _, a in self.cfg.finger_knots] + [self.cfg.finger_closed_deg]
        return math.radians(float(np.interp(c, xs, ys)))

    def thumb_angle_rad(self, name: str) -> float:
        ang = self.cfg.thumb_angles_deg
        check_one_of("thumb", name, ang)
        return math.radians(ang[name])

    def wrist_targets_rad(self, cmd: HandCommand) -> F64:
        """(2,) wrist targets (PS, FE) of a command: its model angles, clamped into the joint limits."""
        c = self.hand.clamp_command(
            cmd.wps_cmd, cmd.wfe_cmd, cmd.fingers_cmd, wps_deg=cmd.wps_deg, wfe_deg=cmd.wfe_deg
        )
        q = np.radians([c.wps_deg, c.wfe_deg])
        return np.clip(q, self.q_lim[:, 0], self.q_lim[:, 1])

    # ------------------------------------------------------------- HandActuator
    def send(self, cmd: HandCommand, *, fingers: bool = False) -> None:
        """Wrist (and optionally fingers) to ``cmd`` (rate-limited, inside the limits)."""
        q = self.wrist_targets_rad(cmd)
        self._ramps["wps"].target, self._ramps["wfe"].target = float(q[0]), float(q[1])
        self.log.append(("send", {"wps_deg": math.degrees(q[0]), "wfe_deg": math.degrees(q[1])}))
        if fingers:
            self.set_fingers_cmd(cmd.fingers_cmd)

    def close_fingers(self, fingers_cmd: int, *, thumb: str | None = None) -> None:
        if thumb is not None:
            self.set_thumb(thumb)
        self.set_fingers_cmd(fingers_cmd)
        self.log.append(("close_fingers", {"fingers_cmd": self.fingers_cmd, "thumb": self.thumb}))

    def go_home(self) -> None:
        c = self.hand.config
        q = np.radians([c.home_wps_deg, c.home_wfe_deg])
        self._ramps["wps"].target, self._ramps["wfe"].target = float(q[0]), float(q[1])
        self.set_fingers_cmd(c.home_fingers_cmd)
        self.set_thumb(self.cfg.home_thumb)
        self.log.append(("go_home", {}))

    # ----------------------------------------------------------------- commands
    def set_fingers_cmd(self, fingers_cmd: float) -> None:
        lo, hi = self._fing_lim
        self.fingers_cmd = int(min(max(round(float(fingers_cmd)), lo), hi))
        self._ramps["fingers"].target = self.finger_angle_rad(self.fingers_cmd)

    def set_thumb(self, name: str) -> None:
        self._ramps["thumb_rot"].target = self.thumb_angle_rad(name)
        self.thumb = name

    def set_wrist_rad(self, q_rad: F64) -> None:
        """Wrist targets (PS, FE) in radians (clamped into the limits)."""
        q = np.clip(np.asarray(q_rad, dtype=np.float64), self.q_lim[:, 0], self.q_lim[:, 1])
        self._ramps["wps"].target, self._ramps["wfe"].target = float(q[0]), float(q[1])

    def servo_state(self) -> dict[str, tuple[float, float]]:
        """Each servo's ``(target, ctrl)`` (radians), for :meth:`set_servo_state` after a probe without physics."""
        return {n: (r.target, r.ctrl) for n, r in self._ramps.items()}

    def set_servo_state(self, state: dict[str, tuple[float, float]]) -> None:
        """Put the servos back as :meth:`servo_state` found them."""
        for n, (target, ctrl) in state.items():
            self._ramps[n].target, self._ramps[n].ctrl = target, ctrl

    def reset_joints(self) -> None:
        """Put every hand joint at its current target, at rest (no physics)."""
        d = self.data
        u = self._closure(self._ramps["fingers"].target)
        for n, r in self._ramps.items():
            r.ctrl = r.target
            q = r.target + (math.radians(self.cfg.thumb_flex_deg) * u if n == "thumb_rot" else 0.0)
            d.ctrl[self.act[n]] = q
            joints = [f"mcp{i}" for i in range(4)] if n == "fingers" else [n]
            for jn in joints:
                d.qpos[self.qadr[jn]] = q
                d.qvel[self.dadr[jn]] = 0.0
        for i in range(4):
            d.qpos[self.qadr[f"pip{i}"]] = self.cfg.distal_coupling * (
                self._ramps["fingers"].target - math.radians(self.cfg.finger_open_deg)
            )
            d.qvel[self.dadr[f"pip{i}"]] = 0.0

    # ----------------------------------------------------------------- forearm
    def forearm_for_camera(self, T_mj_cam: F64, q_rad: F64 | None = None) -> F64:
        """Forearm (wrist base) pose that puts the palm camera at ``T_mj_cam`` with the wrist at ``q_rad``."""
        q = self.wrist_q() if q_rad is None else np.asarray(q_rad, dtype=np.float64)
        return np.asarray(T_mj_cam, dtype=np.float64) @ inverse(self.hand.kinematics.T_base_cam(q))

    def set_forearm(self, T_mj_forearm: F64) -> None:
        """Move the forearm's target (the forearm follows through a stiff weld during physics steps)."""
        T = np.asarray(T_mj_forearm, dtype=np.float64)
        self.data.mocap_pos[self.mocap_id] = T[:3, 3]
        self.data.mocap_quat[self.mocap_id] = quat_wxyz(T[:3, :3])

    def place_forearm(self, T_mj_forearm: F64) -> None:
        """Put the forearm (and its target) at a pose at once, at rest (no physics; call ``mj_forward`` after)."""
        T = np.asarray(T_mj_forearm, dtype=np.float64)
        self.set_forearm(T)
        d = self.data
        d.qpos[self._free_q : self._free_q + 3] = T[:3, 3]
        d.qpos[self._free_q + 3 : self._free_q + 7] = quat_wxyz(T[:3, :3])
        d.qvel[self._free_v : self._free_v + 6] = 0.0

    def forearm(self) -> F64:
        """Current forearm (wrist base) pose in the MuJoCo world."""
        buf = np.zeros(9)
        self._mj.mju_quat2Mat(buf, self.data.mocap_quat[self.mocap_id])
        return make_T(buf.reshape(3, 3), self.data.mocap_pos[self.mocap_id])

    # ----------------------------------------------------------------- state
    def wrist_q(self) -> F64:
        return np.array([self.data.qpos[self.qadr["wps"]], self.data.qpos[self.qadr["wfe"]]])

    def finger_q(self) -> float:
        """Mean MCP angle of the four fingers (the tendon length), radians."""
        return float(np.mean([self.data.qpos[self.qadr[f"mcp{i}"]] for i in range(4)]))

    def finger_speed(self) -> float:
        """Mean MCP speed, rad/s."""
        return float(np.mean([self.data.qvel[self.dadr[f"mcp{i}"]] for i in range(4)]))

    def T_mj_cam(self) -> F64:
        """Palm camera pose (OpenCV frame) in the MuJoCo world, from the current kinematics."""
        return make_T(
            self.data.cam_xmat[self.cam_id].reshape(3, 3) @ R_MJCAM_CV, self.data.cam_xpos[self.cam_id]
        )

    def T_mj_grasp(self) -> F64:
        """Grasp frame H (approach z, closing x, origin G) in the MuJoCo world."""
        return make_T(self.data.site_xmat[self.site_id].reshape(3, 3), self.data.site_xpos[self.site_id])

    # ----------------------------------------------------------------- physics
    def _closure(self, finger_ctrl_rad: float) -> float:
        lo, hi = math.radians(self.cfg.finger_open_deg), math.radians(self.cfg.finger_closed_deg)
        return min(max((finger_ctrl_rad - lo) / (hi - lo), 0.0), 1.0)

    def step(self, n: int = 1) -> None:
        """Advance physics ``n`` steps, moving the actuator targets towards the commands at their speeds."""
        mj, m, d = self._mj, self.model, self.data
        dt = float(m.opt.timestep)
        flex = math.radians(self.cfg.thumb_flex_deg)
        a_thumb = self.act["thumb_rot"]
        for _ in range(n):
            for name, r in self._ramps.items():
                d.ctrl[self.act[name]] = r.advance(dt)
            d.ctrl[a_thumb] += flex * self._closure(self._ramps["fingers"].ctrl)
            mj.mj_step(m, d)

    def settled(self) -> bool:
        """Whether the wrist and fingers reached their ramps' targets."""
        return all(abs(r.target - r.ctrl) < 1e-9 for r in self._ramps.values())

    def contacts_with(self, body_id: int) -> ContactSummary:
        """Contacts between the hand's collision geoms and body ``body_id`` right now."""
        mj, m, d = self._mj, self.model, self.data
        out = ContactSummary()
        f6 = np.zeros(6)
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            if self._geom_is_hand[g1] and m.geom_bodyid[g2] == body_id:
                hg = g1
            elif self._geom_is_hand[g2] and m.geom_bodyid[g1] == body_id:
                hg = g2
            else:
                continue
            mj.mj_contactForce(m, d, i, f6)
            out.normal_force_n += abs(float(f6[0]))
            out.geoms.add(m.geom(hg).name)
            if not self._geom_is_palm[hg]:
                out.finger_or_thumb = True
        return out

    def contact_force_other(self, exclude_body: int | None = None) -> float:
        """Total normal force between the hand and everything except ``exclude_body`` (the table, walls, ...)."""
        mj, m, d = self._mj, self.model, self.data
        f6 = np.zeros(6)
        tot = 0.0
        for i in range(d.ncon):
            con = d.contact[i]
            g1, g2 = int(con.geom1), int(con.geom2)
            if self._geom_is_hand[g1] == self._geom_is_hand[g2]:
                continue
            other = g2 if self._geom_is_hand[g1] else g1
            if exclude_body is not None and m.geom_bodyid[other] == exclude_body:
                continue
            mj.mj_contactForce(m, d, i, f6)
            tot += abs(float(f6[0]))
        return tot
