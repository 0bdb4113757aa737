"""A long session's memory: the summary it builds keeps numbers, never the attempts' frames (each attempt's
event carries its frames, depth and cloud: kept, a 30-minute session grew by gigabytes)."""

from __future__ import annotations

import gc

from fakes import FakeEmg, TestClock, cocontraction_at, drive, make_loop

from byogg.live.events import AttemptEnded
from byogg.types import DepthMap, RgbFrame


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
