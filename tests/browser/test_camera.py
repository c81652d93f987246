"""A tab of an arm studio frames the arm, also when the page loads slowly (a busy machine).

Seen in CI: the planar arm shown from the single link's close-up camera, when the page applied
the server's initial camera after the tab's own camera message (see ``Studio.__init__``).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np
import pytest

from robolab.app.scene import camera_for


@pytest.mark.browser
def test_an_arm_studio_page_shows_the_arms_framing_with_a_core_busy(
    busy_core: None, make_studio: Any, ready_page: Any
) -> None:
    """The camera the page reports is camera_for(robot) after each of three first visits."""
    for _ in range(3):
        studio = make_studio("planar_2r")
        page, session = ready_page(studio)
        want_pos, want_look = (np.array(v) for v in camera_for(studio.robot))
        cam = session.target.camera
        # The page reports its camera on every change: wait (a condition) for it to agree.
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            if np.allclose(cam.position, want_pos, atol=1e-3) and np.allclose(
                cam.look_at, want_look, atol=1e-3
            ):
                break
            page.wait_for_timeout(100)  # the page's own clock: lets it send its report
        assert np.allclose(cam.position, want_pos, atol=1e-3), (cam.position, want_pos)
        assert np.allclose(cam.look_at, want_look, atol=1e-3), (cam.look_at, want_look)
        page.context.close()
