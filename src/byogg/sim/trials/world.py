"""The world of one trial: the tabletop with the target and the simulated Hannes hand, the subject, the reach,
the clock, the palm camera and the optional video recorder.

The world's seeds are ``(seed, subject, trial)``: the scene, the subject and the reach are the same for every
method. MuJoCo comes with the ``sim`` extra.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from byogg.errors import ConfigError, require_package
from byogg.geometry.se3 import inverse, make_T
from byogg.hand.hannes import HannesConfig, HannesHand
from byogg.sim.approach import ApproachConfig, ApproachPlan, plan_approach
from byogg.sim.judge import JudgeResult, lift_and_hold, move_forearm
from byogg.sim.profiles import minimum_jerk_pose
from byogg.sim.render import SceneRenderer
from byogg.sim.scene import GROUP_OBJECT, GROUP_STRUCTURE, GROUP_TARGET
from byogg.sim.trial_scene import OBSERVER_K, build_trial_scene, observer_scene
from byogg.sim.trials.config import StudyConfig
from byogg.sim.trials.result import TrialSpec
from byogg.sim.users import SubjectModel, Tremor, make_subject
from byogg.types import RgbFrame

__all__ = ["Recorder", "World"]

_RENDER_GROUPS = (GROUP_STRUCTURE, GROUP_OBJECT, GROUP_TARGET)


class Recorder:
    """Observer frames at 15 fps and palm frames, for ``--video``."""

    def __init__(self, scene) -> None:
        self.r = SceneRenderer(observer_scene(scene), OBSERVER_K)
        self.frames: list[np.ndarray] = []
        self.palm_frames: list[np.ndarray] = []
        self.next_t = 0.0

    def maybe(self, t: float) -> None:
        if t + 1e-9 >= self.next_t:
            self.frames.append(self.r.render(None, rgb=True, depth=False, labels=False).rgb)
            self.next_t = t + 1.0 / 15.0

    def palm(self, rgb: np.ndarray) -> None:
        self.palm_frames.append(rgb)

    def close(self) -> None:
        self.r.close()


class World:
    """Scene, hand, clock, renderer and the optional video recorder of one trial.

    Attributes:
        cfg: the study.
        hand: the Hannes model of the simulated hand (limits, kinematics, its own mapping).
        rng_world, rng_user, rng_method: the trial's random streams (scene and reaches; the user; the SSC user).
        scene, sim: the MuJoCo tabletop and the simulated hand in it.
        subject: the simulated subject.
        plan, forearm_path: the current reach and the forearm poses along it ((n, 4, 4), MuJoCo world).
        table_guard: while True (the hand closes) the user keeps the hand off the table.

    Raises:
        ConfigError: no valid scene, or no reach that keeps the hand clear of it (the trial is void).
    """

    def __init__(self, spec: TrialSpec, cfg: StudyConfig, *, record: bool) -> None:
        mj = require_package("mujoco", "sim")
        self.cfg = cfg
        tc = cfg.trial
        self.hand = HannesHand(HannesConfig(right_hand_fold_wps=tc.right_hand_fold_wps))
        ss = np.random.SeedSequence([spec.seed, spec.subject, spec.trial, 11])
        self.rng_world, self.rng_user, self.rng_method = (np.random.default_rng(s) for s in ss.spawn(3))
        self.scene, self.sim = build_trial_scene(
            tc.scene,
            self.rng_world,
            intrinsics=tc.camera,
            target=spec.object,
            n_objects=cfg.study.clutter,
            hand=self.hand,
            hand_cfg=tc.hand,
        )
        self.subject: SubjectModel = make_subject(spec.seed, spec.subject)
        self.acfg = ApproachConfig(
            mean_speed_mps=(0.9 * self.subject.reach_speed_mps, 1.1 * self.subject.reach_speed_mps),
            standoff_m=tc.user.standoff_m,
            tremor_pos_m=(0.5 * self.subject.tremor_m, self.subject.tremor_m),
        )
        self.q_home = self.hand.q_home_rad.copy()
        self.plan, self.forearm_path = self.draw_reach()
        self.tremor = Tremor.draw(self.subject.tremor_m, self.rng_user)
        self.target = self.scene.target
        self.t0_phys = float(self.scene.data.time)
        self.sim.place_forearm(self.forearm_path[0])
        self.sim.reset_joints()
        mj.mj_forward(self.scene.model, self.scene.data)
        self.rest_com_z = float(self.scene.data.xipos[self.target.body_id][2])
        self.T_obj_rest = self.target_pose()
        self.renderer = SceneRenderer(self.scene, tc.camera)
        self.recorder = Recorder(self.scene) if record else None
        self.table_guard = False
        self.raised_m = 0.0  # how far the user raised the closing hand off the table (this attempt)
        self._steps = 0
        self.R_F_wrap0: np.ndarray | None = None  # the forearm before the first wrap of this reach

    # ---- reaches
    def draw_reach(self) -> tuple[ApproachPlan, np.ndarray]:
        """A reach to the target where the scene's objects are now: ``(plan, forearm path (n, 4, 4))``.

        The user's reach keeps the hand itself clear of everything (people see their hand): a reach whose hand
        (wrist at home) would touch the table or an object is drawn again, ``max_reach_draws`` times at most.
        The checks place the hand without physics and put everything back as it was.

        Raises:
            ConfigError: no reach keeps the hand clear of the scene.
        """
        for _ in range(self.cfg.trial.user.max_reach_draws):
            plan = plan_approach(self.scene, self.acfg, self.rng_world, table_margin_m=0.04)
            path = np.array([self.sim.forearm_for_camera(T, self.q_home) for T in plan.T_mj_cam])
            if self._path_clear(path):
                return plan, path
        raise ConfigError("trial: no reach keeps the hand clear of the scene")

    def _path_clear(self, path: np.ndarray) -> bool:
        mj = require_package("mujoco", "sim")
        m, d = self.scene.model, self.scene.data
        qpos, qvel, ctrl = d.qpos.copy(), d.qvel.copy(), d.ctrl.copy()
        mocap_pos, mocap_quat = d.mocap_pos.copy(), d.mocap_quat.copy()
        servos = self.sim.servo_state()
        ok = True
        for T in path[:: max(1, len(path) // 30)].tolist() + [path[-1]]:
            self.sim.place_forearm(np.asarray(T))
            self.sim.reset_joints()
            mj.mj_forward(m, d)
            if any(
                self.sim.is_hand_geom(int(d.contact[i].geom1))
                or self.sim.is_hand_geom(int(d.contact[i].geom2))
                for i in range(d.ncon)
            ):
                ok = False
                break
        d.qpos[:], d.qvel[:], d.ctrl[:] = qpos, qvel, ctrl
        d.mocap_pos[:], d.mocap_quat[:] = mocap_pos, mocap_quat
        self.sim.set_servo_state(servos)
        mj.mj_forward(m, d)
        return ok

    def new_reach(self) -> bool:
        """A further attempt's start: the user lifts the open hand ``retry.lift_m`` clear and takes it to the
        start of a new reach, drawn where the objects lie now (an attempt may have pushed or knocked them over:
        :meth:`resettle`). Returns False when no reach keeps the hand clear or the trial's time is up."""
        speed = self.subject.reach_speed_mps
        lift_m = self.cfg.trial.retry.lift_m
        T_up = self.sim.forearm()
        T_up[2, 3] += lift_m
        move_forearm(self.sim, T_up, max(0.3, lift_m / speed), tremor=self.tremor, on_step=self.record)
        self.resettle()
        try:
            self.plan, self.forearm_path = self.draw_reach()
        except ConfigError:
            return False
        start = self.forearm_path[0]
        dist_m = float(np.linalg.norm(start[:3, 3] - T_up[:3, 3]))
        move_forearm(self.sim, start, max(0.5, dist_m / speed), tremor=self.tremor, on_step=self.record)
        self.R_F_wrap0 = None  # a new reach: the forearm's limits count from its new pose
        self.raised_m = 0.0
        return self.t < self.cfg.trial.max_trial_s

    def resettle(self) -> None:
        """Take the objects' poses now as where they rest (after an attempt pushed or knocked them over): the
        reach planner, the judge's lift reference and :meth:`follow_target` use them from here on."""
        for o in self.scene.objects:
            T = self.body_pose(o.body_id)
            if float((T[:3, :3] @ o.T_mj_obj[:3, :3].T)[2, 2]) < math.cos(math.radians(20.0)):
                o.rest_pose = "moved"  # tipped over: no longer its drawn rest pose
            o.T_mj_obj = T
        self.rest_com_z = float(self.scene.data.xipos[self.target.body_id][2])
        self.T_obj_rest = self.target_pose()

    # ---- poses
    def body_pose(self, body_id: int) -> np.ndarray:
        """(4, 4) a body's pose now (MuJoCo world)."""
        d = self.scene.data
        return make_T(np.asarray(d.xmat[body_id], dtype=np.float64).reshape(3, 3), d.xpos[body_id])

    def target_pose(self) -> np.ndarray:
        """(4, 4) the target body's pose now (MuJoCo world)."""
        return self.body_pose(self.target.body_id)

    def follow_target(self, G_mj: np.ndarray, R_H_des: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The same grasp on the target where it is now (the user sees the object; it may have been pushed or
        knocked over by the first attempt): ``G_mj``/``R_H_des`` moved by the target's motion since rest."""
        T_d = self.target_pose() @ inverse(self.T_obj_rest)
        return T_d[:3, :3] @ np.asarray(G_mj) + T_d[:3, 3], T_d[:3, :3] @ np.asarray(R_H_des)

    # ---- the clock
    @property
    def t(self) -> float:
        """The trial's clock (s)."""
        return float(self.scene.data.time) - self.t0_phys

    def step_time(self, seconds: float) -> None:
        """Step the physics for ``seconds`` (the table guard acts every 5 steps)."""
        n = max(0, int(round(seconds / float(self.scene.model.opt.timestep))))
        for _ in range(n):
            self.sim.step(1)
            self.record()
            self._steps += 1
            if self.table_guard and self._steps % 5 == 0:
                self._keep_off_surfaces()

    def _keep_off_surfaces(self) -> None:
        """While the hand closes the user keeps it off the table (and other things): when the hand presses on
        anything but the target with more than ``stop_force_n`` they raise the forearm a little (at most
        ``close_raise_max_m`` in all), as people do when their fingertips scrape the table."""
        u = self.cfg.trial.user
        if self.raised_m >= u.close_raise_max_m:
            return
        if self.sim.contact_force_other(exclude_body=self.target.body_id) > u.stop_force_n:
            T = self.sim.forearm()
            dz = min(u.close_raise_step_m, u.close_raise_max_m - self.raised_m)
            T[2, 3] += dz
            self.raised_m += dz
            self.sim.set_forearm(T)

    def record(self, *_: Any) -> None:
        """A video frame when one is due (``--video``); a no-op otherwise."""
        if self.recorder is not None:
            self.recorder.maybe(self.t)

    # ---- the palm camera
    def render_frame(self, index: int) -> RgbFrame:
        """The palm camera's frame now (RGB and the true depth, at the trial clock)."""
        out = self.renderer.render(None, rgb=True, depth=True, labels=False, groups=_RENDER_GROUPS)
        if self.recorder is not None:
            self.recorder.palm(out.rgb)
        return RgbFrame(
            image_rgb_u8=out.rgb,
            intrinsics=self.cfg.trial.camera,
            timestamp_s=self.t,
            index=index,
            depth_sensor_m=out.depth_m,
        )

    def close(self) -> None:
        self.renderer.close()
        if self.recorder is not None:
            self.recorder.close()

    # ---- the user's hand
    def follow_path(self, poses: np.ndarray, fps: float, on_frame=None) -> int | None:
        """Move the forearm through ``poses`` at ``fps`` (minimum jerk between samples, physics stepping);
        ``on_frame(k)`` after each sample; stops when it returns True (returns that k)."""
        dt = float(self.scene.model.opt.timestep)
        n_sub = max(1, int(round(1.0 / fps / dt)))
        for k in range(1, len(poses)):
            for j in range(1, n_sub + 1):
                self.sim.set_forearm(minimum_jerk_pose(poses[k - 1], poses[k], j / n_sub))
                self.sim.step(1)
                self.record()
            if on_frame is not None and on_frame(k):
                return k
        return None

    def open_hand(self, max_s: float = 1.5) -> None:
        """The fingers back to open (the thumb keeps its pre-shape); steps until they stop."""
        self.table_guard = False
        self.sim.set_fingers_cmd(float(self.hand.config.fingers_cmd_limits[0]))
        self.wait_fingers(max_s)

    def wait_fingers(self, max_s: float = 1.5, tick=None) -> None:
        """Step until the fingers stop moving (they stall on the object or reach the command)."""
        still = 0.0
        t0 = self.t
        while self.t - t0 < max_s:
            self.step_time(0.01)
            if tick is not None:
                tick(self.t)
            still = still + 0.01 if abs(self.sim.finger_speed()) < 0.05 and self.sim.settled() else 0.0
            if still >= 0.15:
                break

    def judge(self, tick=None) -> JudgeResult:
        """Lift and hold (:func:`byogg.sim.judge.lift_and_hold`); ``tick(t)`` every 5 physics steps."""
        self.table_guard = False
        t_now = self.t
        cnt = [0]

        def on_step(k: int) -> None:
            self.record()
            cnt[0] += 1
            if tick is not None and cnt[0] % 5 == 0:
                tick(t_now + cnt[0] * float(self.scene.model.opt.timestep))

        return lift_and_hold(
            self.sim,
            self.target.body_id,
            self.rest_com_z,
            self.cfg.trial.judge,
            t0_s=t_now,
            tremor=self.tremor,
            on_step=on_step,
        )
