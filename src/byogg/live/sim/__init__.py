"""The whole live path without hardware: ``sim`` camera, EMG source and hand sharing one MuJoCo world.

``byogg live --camera sim --emg sim --hand sim --trials N`` runs the live loop against the world of
``byogg sim trials``: a simulated user (the study's user model and seeds) does the study's first N trials in
real time. They co-contract (the EMG source gives their envelopes), reach for the target along the study's path
at the session clock, wrap the hand around it when the hand's wrist moves, and the judge lifts and holds once
the controller closed the fingers; each trial's row goes to ``trials.csv`` (``byogg analyze trials`` reads it).

* :class:`SimRig` (:mod:`.rig`): the world and its user; one per session.
* :class:`SimCamera`, :class:`SimEmg`, :class:`SimHand` (:mod:`.components`): its live components, registered as
  ``sim`` in :data:`byogg.hw.sources.CAMERA`, :data:`byogg.hw.sources.EMG` and :data:`byogg.hw.base.PROSTHESIS`.
  They share a world by a rig object or by the ``world`` name in their (equal) :class:`SimWorldConfig`.
* :class:`SimObserver` (:mod:`.senses`): the session observer through which the user sees the selected grasp
  and the controller's state (``rig.observer``; add it to the session's observers).
* :mod:`.user`: the user of one trial; :mod:`.paced`: the user's time, paced by the session clock.

How to drive it (what the live loop does): open the camera first (its thread renders and builds the scenes),
then the EMG source with the same clock, connect the hand, add ``camera.observer`` to the session; read frames
and EMG at camera rate and command the hand; stop when ``camera.exhausted`` (every trial is done); close all
three. The user begins the first trial once frames and EMG have been read and the hand is connected.
"""

from byogg.live.sim.components import SimCamera, SimEmg, SimHand, open_worlds, sim_components
from byogg.live.sim.config import SimWorldConfig, live_study, live_trials
from byogg.live.sim.rig import SimRig
from byogg.live.sim.senses import SimObserver

__all__ = [
    "SimCamera",
    "SimEmg",
    "SimHand",
    "SimObserver",
    "SimRig",
    "SimWorldConfig",
    "live_study",
    "live_trials",
    "open_worlds",
    "sim_components",
]
