"""A Hannes hand for MuJoCo, generated in code: forearm, 2R wrist, palm camera, coupled fingers, thumb.

Frames and units: metres, radians inside, degrees and integer commands only at the command
boundary (:class:`byogg.hand.hannes.HannesHand`). The chain follows the project's Hannes model
(:class:`byogg.hand.hannes.HannesKinematics`):

* ``forearm``: a mocap body (the simulated user moves it; 6-DoF, kinematic), its frame is the
  wrist *base* frame: y along the forearm;
* ``wps``: hinge about base y through the origin (pronation-supination), limits ``wps_limits_deg``;
* ``wfe``: hinge about ``(0, 0, -1)`` through ``(0, L1, 0)`` (flexion-extension), limits ``wfe_limits_deg``;
* ``hand``: the end-effector frame ``(0, L1 + L2, 0)`` at home; ``R_base_ee(q) = Ry(q_ps) Rz(-q_fe)``;
* ``palm_cam``: the palm camera at ``T_ee_cam`` (rotation Rz(90) Ry(90) Rx(-15), offset (-20, 0, 0) mm)
  with the exact pinhole intrinsics of the pipeline (:func:`byogg.sim.render.camera_intrinsic_attributes`).
  Rendered frames come from this camera, so the camera pose the pipeline estimates is the wrist's.

The grasping part is built in the *grasp frame* ``H`` fixed to the hand: ``H`` is the parallel-jaw
gripper frame that the authors' mapping puts on the hand at home (``R_ee_H = R_ee_cam (Rz(gamma) Ry(beta))^T``
with gamma = -90, beta = -45 deg): z_H is the grasp approach, x_H the closing direction (the gripper
baseline), the origin G is the point the hand closes on, ``grasp_depth_m`` in front of the palm. A grasp
mapped by :meth:`byogg.hand.hannes.HannesHand.map_grasp` is therefore executed with the generator's own
approach and baseline; the real Hannes finger geometry is not public, so this is the modelling choice
that keeps the mapping and the hand consistent.

* palm: a box behind G, normal z_H;
* fingers: four fingers (two phalanges each) on the +x_H side driven by ONE actuator on a fixed
  tendon whose length is the mean MCP angle (a differential, as the Hannes' single motor: a finger
  stopped by the object lets the others close on), each distal joint coupled to its MCP by a joint
  equality (``pip = distal_coupling * (mcp - open)``: straight when open); they close towards the thumb
  (-x_H). Open, the fingers lie back towards the palm plane (MCP -70 deg, tips level with G, as an open
  hand's extended fingers). The finger command (0 open .. 70 closed, authors' units) maps piecewise
  linearly onto the MCP angle (``finger_knots``), calibrated so that the authors' width map, a closing
  target past the object, drives the fingers 15-45 deg past first contact; a stiff position servo with
  a torque limit gives a bounded grip force (an adaptive grip: the fingers stop on the object and
  squeeze it);
* thumb: one hinge on the -x_H side with discrete positions (``lateral``, ``pinch``, ``power``), as
  the Hannes API (its thumb pre-shapes are discrete);
* collision: capsules and boxes (group 3, hidden from the pipeline's renders) with rubber-like
  friction, torsional friction (condim 4) and stiff contacts; the forearm and wrist shells do not
  collide.

Modules: :mod:`~byogg.sim.hannes_mjcf.config` (:class:`HannesMjcfConfig`, the grasp frame),
:mod:`~byogg.sim.hannes_mjcf.build` (:func:`add_hannes`), :mod:`~byogg.sim.hannes_mjcf.runtime`
(:class:`SimHannes`), :mod:`~byogg.sim.hannes_mjcf.envelope` (the open hand alone and its box).

:class:`SimHannes` is the runtime: it maps :class:`~byogg.types.HandCommand` to actuator targets
through the Hannes model (every target clamped to the joint limits), rate-limits the wrist and
fingers, moves the forearm, reads the camera pose and the hand-object contacts. It satisfies the
controller's ``HandActuator`` protocol (``send``, ``close_fingers``, ``go_home``).
"""

from byogg.sim.hannes_mjcf.build import add_hannes
from byogg.sim.hannes_mjcf.config import HAND_GROUP, HannesMjcfConfig, grasp_frame_in_ee
from byogg.sim.hannes_mjcf.envelope import open_hand_envelope_m, open_hand_model
from byogg.sim.hannes_mjcf.runtime import ContactSummary, SimHannes
from byogg.sim.render import R_MJCAM_CV

__all__ = [
    "HAND_GROUP",
    "HannesMjcfConfig",
    "add_hannes",
    "SimHannes",
    "ContactSummary",
    "grasp_frame_in_ee",
    "open_hand_envelope_m",
    "open_hand_model",
    "R_MJCAM_CV",
]
