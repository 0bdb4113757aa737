"""Renderers in two threads: a context is current in one thread only, so a renderer made in another thread
(a live session's loop) while the main thread holds its context renders with a context of its own."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from byogg.sim.render import SceneRenderer

mujoco = pytest.importorskip("mujoco")

from test_render import ODD_K, _sphere_scene  # noqa: E402


def test_a_renderer_in_another_thread_while_the_main_thread_holds_its_context():
    K = ODD_K
    pts = K.unproject(np.array([[160.0, 120.0]]), np.array([0.5]))
    with SceneRenderer(_sphere_scene(K, pts), K) as r:  # the main thread's context is now current here
        main = r.render(np.eye(4), rgb=False).labels
        got: dict = {}

        def other():
            try:
                with SceneRenderer(_sphere_scene(K, pts), K) as r2:
                    got["labels"] = r2.render(np.eye(4), rgb=False).labels
            except Exception as e:  # the failure is the test's result
                got["error"] = repr(e)

        t = threading.Thread(target=other)
        t.start()
        t.join(60)
        assert "error" not in got, got.get("error")
        np.testing.assert_array_equal(got["labels"], main)
        again = r.render(np.eye(4), rgb=False).labels  # the main thread's renderer still works
    np.testing.assert_array_equal(again, main)
