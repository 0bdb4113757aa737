"""meta.json's optional ``timestamps`` (a recorded session's real capture times), read by byogg.io.sequence."""

from __future__ import annotations

import json

import pytest

from byogg.errors import SequenceError
from byogg.io.sequence import open_sequence


def _meta(seq, **fields):
    meta = json.loads((seq / "meta.json").read_text())
    meta.update(fields)
    (seq / "meta.json").write_text(json.dumps(meta))


def test_frames_have_the_recorded_times(small_seq):
    ts = [0.5, 0.52, 0.61, 0.64, 0.70, 0.71, 0.9, 1.25]
    _meta(small_seq, timestamps=ts)
    seq = open_sequence(small_seq)
    assert [seq.timestamp_s(i) for i in range(8)] == ts
    assert [f.timestamp_s for f in seq.frames()] == ts
    assert seq.fps == 30.0  # the nominal rate stays


def test_without_timestamps_or_with_an_fps_override_frame_i_is_at_i_over_fps(small_seq):
    seq = open_sequence(small_seq)
    assert seq.timestamps_s is None and [seq.timestamp_s(i) for i in range(3)] == [0.0, 1 / 30, 2 / 30]
    _meta(small_seq, timestamps=[0.1 * i for i in range(8)])
    seq = open_sequence(small_seq, fps=10.0)
    assert seq.timestamps_s is None and seq.timestamp_s(3) == 0.3


@pytest.mark.parametrize("ts, match", [
    ([0.1] * 8, "must be finite and strictly increasing"),
    ([0.0, 0.1], r"must have one time per frame \(8\), got 2"),
    ("0.1 0.2", "must be a list of numbers"),
    ([0, 1, 2, 3, 4, 5, 6, True], "must be a list of numbers"),
    ([0, 1, 2, 3, 4, 5, 6, None], "must be a list of numbers"),
])
def test_bad_timestamps_are_named(small_seq, ts, match):
    _meta(small_seq, timestamps=ts)
    with pytest.raises(SequenceError, match=rf"meta.json: field 'timestamps' {match}"):
        open_sequence(small_seq)
