"""EmgAligner: frames outside an approach wait for the EMG samples of their capture time (or ``wait_s``)."""

from __future__ import annotations

from byogg.hw.sources import EmgSample
from byogg.live.align import EmgAligner


def _s(t: float) -> EmgSample:
    return EmgSample(t, 0.1, 0.1)


def test_a_frame_waits_for_its_samples_then_goes_in_order():
    a = EmgAligner(wait_s=0.1)
    a.hold("f1", 1.00, received_s=1.01)
    a.hold("f2", 1.033, received_s=1.04)
    assert a.ready(1.02, emg_done=False) == [] and a.waiting == 2
    a.add([_s(0.995), _s(1.005)])
    assert a.ready(1.045, emg_done=False) == [("f1", 1.01)]  # f2's samples are not in yet
    assert [s.t_s for s in a.samples_up_to(1.00)] == [0.995]
    assert a.ready(1.15, emg_done=False) == [("f2", 1.04)]  # it waited wait_s: taken without them
    assert [s.t_s for s in a.samples_up_to(2.0)] == [1.005]


def test_no_more_samples_releases_every_frame_and_take_all_empties():
    a = EmgAligner(wait_s=10.0)
    for i in range(3):
        a.hold(i, float(i), received_s=float(i))
    assert [f for f, _ in a.ready(0.5, emg_done=True)] == [0, 1, 2]
    a.hold("x", 5.0, received_s=5.0)
    a.hold("y", 6.0, received_s=6.0)
    assert [f for f, _ in a.take_all()] == ["x", "y"] and a.waiting == 0


def test_samples_out_of_order_are_dropped_and_counted():
    a = EmgAligner(wait_s=0.1)
    a.add([_s(1.0), _s(0.9), _s(1.1)])
    assert [s.t_s for s in a.samples_up_to(5.0)] == [1.0, 1.1] and a.out_of_order == 1
