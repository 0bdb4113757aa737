"""A long session's memory: the summary it builds keeps numbers, never the attempts' frames (each attempt's
event carries its frames, depth and cloud: kept, a 30-minute session grew by gigabytes), and the simulated
user keeps the newest reference only."""

from __future__ import annotations

import gc

import numpy as np
from fakes import K_SMALL, FakeEmg, TestClock, cocontraction_at, drive, make_loop

from byogg.live.events import AttemptEnded, ReferenceReady
from byogg.live.sim.senses import SimObserver
from byogg.pipeline import Reference
from byogg.types import DepthMap, GraspSet, PointCloud, RgbFrame


def _reachable(root: object, limit: int = 200_000) -> list[object]:
    """Every object reachable from ``root`` (gc's referents, breadth first, at most ``limit``)."""
    seen, out, todo = {id(root)}, [], [root]
    while todo and len(out) < limit:
        obj = todo.pop()
        out.append(obj)
        for r in gc.get_referents(obj):
            if id(r) not in seen and not isinstance(r, type):
                seen.add(id(r))
                todo.append(r)
    return out


def test_the_session_summary_keeps_no_frame_of_its_attempts():
    clock = TestClock()
    t0 = clock()
    loop, rec = make_loop(clock, emg=FakeEmg(clock, cocontraction_at(t0 + 0.5, t0 + 4.0)))
    drive(loop, t0 + 8.0)
    loop.finish()
    ended = rec.of(AttemptEnded)
    assert len(ended) == 2 and all(len(a.frames) > 10 for a in ended)
    kept = [o for o in _reachable(loop.summary) if isinstance(o, (RgbFrame, DepthMap, AttemptEnded))]
    assert not kept, f"the summary keeps {len(kept)} frames, depth maps or attempt events"
    assert [a["status"] for a in loop.summary.result()["attempts"]] == ["grasped", "grasped"]


def _reference(t_s: float) -> Reference:
    K = K_SMALL
    frame = RgbFrame(image_rgb_u8=np.zeros((K.height_px, K.width_px, 3), np.uint8), intrinsics=K, timestamp_s=t_s)
    g = GraspSet(contacts_m=np.array([[0.0, 0.0, 0.4]]), approaches=np.array([[0.0, 0.0, 1.0]]),
                 baselines=np.array([[1.0, 0.0, 0.0]]), widths_m=np.array([0.04]), scores=np.array([0.9]))
    return Reference(frame=frame, depth=DepthMap.from_raw(np.full((K.height_px, K.width_px), 0.4), K),
                     cloud=PointCloud(points_cam_m=np.zeros((1, 3), np.float32)), grasps=g, centres_m=g.centres_m(),
                     timings_ms={})


def test_the_simulated_user_keeps_the_newest_reference_only():
    obs = SimObserver()
    refs = [_reference(float(t)) for t in range(10)]
    for t, ref in enumerate(refs):
        obs.handle(ReferenceReady(t_s=float(t), attempt=t + 1, reference=ref, compute_ms=1.0))
        assert obs.reference_since(float(t)) is ref and obs.reference_since(t + 0.5) is None
    kept = [o for o in _reachable(obs) if isinstance(o, Reference)]
    assert kept == [refs[-1]]
