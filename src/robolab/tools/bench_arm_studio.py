"""Frame-rate benchmark of the live arm: ``python -m robolab.tools.bench_arm_studio``.

Starts a real studio (:class:`robolab.app.Studio`) and connects N headless websocket clients
that speak viser's protocol like the browser does (they send the camera message that makes
viser open a session, then read everything the server sends, without rendering). Each
client's session gets the robot, every arm is set moving (a long quintic move, so poses keep
changing) and, for ``--seconds``, the benchmark counts

- the animation frames each session pushed per second (target: :data:`~robolab.app.
  arm_runner.FPS` = 30; the ratio to it is printed),
- the websocket messages and bytes each client received per second,
- the process CPU time per pushed frame (all threads: simulation, posing, plots, viser);

and with ``--browser N``, for N real Chromium pages: the frames their sessions pushed, the
websocket messages each page received and the frames each page rendered per second (headless
Chromium renders WebGL in software, SwiftShader, on the same CPU as the studio).

As the baseline measured in the same run it times one pose update both ways on a server
with no client: viser's ``ViserUrdf.update_cfg`` (yourdfpy forward kinematics on the shared
scene graph, under the process-wide lock) and the studio's ``RobotView.set_theta``.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import statistics
import threading
import time
from typing import Any

__all__ = ["HeadlessClient", "main"]


class HeadlessClient:
    """A viser client without a browser: connects, sends a camera, drains the socket."""

    def __init__(self, url: str) -> None:
        import msgspec
        import viser
        from viser import _messages as vm
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol

        self._ws = connect(
            url.replace("http://", "ws://"),
            subprotocols=[Subprotocol(f"viser-v{viser.__version__}")],
            max_size=None,
        )
        cam = vm.ViewerCameraMessage(
            wxyz=(1.0, 0.0, 0.0, 0.0),
            position=(1.5, -1.5, 1.0),
            fov=1.0,
            near=0.01,
            far=100.0,
            image_height=800,
            image_width=1280,
            look_at=(0.0, 0.0, 0.3),
            up_direction=(0.0, 0.0, 1.0),
        )
        # viser opens the session on the first camera message, as for a browser tab.
        self._ws.send(msgspec.msgpack.encode(cam.as_serializable_dict()))
        self._lock = threading.Lock()
        self.messages = 0
        """Websocket messages received."""
        self.bytes = 0
        """Bytes received."""
        self._stop = False
        self._thread = threading.Thread(target=self._drain, daemon=True)
        self._thread.start()

    def _drain(self) -> None:
        while not self._stop:
            try:
                m = self._ws.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:
                return
            with self._lock:
                self.messages += 1
                self.bytes += len(m)

    def counts(self) -> tuple[int, int]:
        """(messages, bytes) so far."""
        with self._lock:
            return self.messages, self.bytes

    def close(self) -> None:
        """Disconnect."""
        self._stop = True
        with contextlib.suppress(Exception):
            self._ws.close()
        self._thread.join(2.0)


def _baseline(robot_name: str, repeat: int) -> tuple[float, float]:
    import numpy as np
    import viser
    from viser.extras import ViserUrdf

    from ..app.arm_plan import robot_by_name
    from ..app.scene import RobotView, urdf_lock

    robot = robot_by_name(robot_name)
    with contextlib.redirect_stdout(io.StringIO()):
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        ref = ViserUrdf(server, robot.urdf, root_node_name="/baseline")
        view = RobotView(server, robot)
        thetas = [robot.home + 0.3 * np.sin(0.01 * k + np.arange(robot.nv)) for k in range(repeat)]

        def naive() -> float:
            t0 = time.perf_counter()
            for th in thetas:
                with urdf_lock(), server.atomic():
                    ref.update_cfg(robot.display_cfg(th))
            return (time.perf_counter() - t0) / repeat

        def fast() -> float:
            t0 = time.perf_counter()
            for th in thetas:
                view.set_theta(th)
            return (time.perf_counter() - t0) / repeat

        naive()
        fast()
        return (
            1e3 * statistics.median(naive() for _ in range(5)),
            1e3 * statistics.median(fast() for _ in range(5)),
        )
    finally:
        with contextlib.redirect_stdout(io.StringIO()):
            server.stop()


def _run(studio: Any, n: int, seconds: float, settings: dict[str, Any]) -> dict[str, float]:
    from ..app.arm_runner import FPS

    clients = [HeadlessClient(studio.url) for _ in range(n)]
    try:
        sessions = studio.wait_sessions(n, timeout=120)
        if len(sessions) < n:
            raise RuntimeError(f"only {len(sessions)} of {n} sessions opened")
        for s in sessions:
            s.apply(settings)
        for s in sessions:
            if not s.wait_settled(120):
                raise RuntimeError("a session did not settle")
            s.pane("arm").on_reset()
            s.pane("arm").runner.idle(30)
        for s in sessions:
            s.pane("arm").on_play()
        time.sleep(0.5)  # every runner is ticking
        f0 = [s.pane("arm").runner.frames for s in sessions]
        c0 = [c.counts() for c in clients]
        cpu0, t0 = time.process_time(), time.perf_counter()
        time.sleep(seconds)
        cpu1, t1 = time.process_time(), time.perf_counter()
        f1 = [s.pane("arm").runner.frames for s in sessions]
        c1 = [c.counts() for c in clients]
        for s in sessions:
            s.pane("arm").runner.pause()
        errors = [
            e for s in sessions for e in (s.internal_errors + s.pane("arm").runner.internal_errors)
        ]
        if errors:
            raise RuntimeError("internal error in a session:\n" + errors[-1])
        dt = t1 - t0
        fps = [(b - a) / dt for a, b in zip(f0, f1, strict=True)]
        frames = sum(b - a for a, b in zip(f0, f1, strict=True))
        return {
            "fps_min": min(fps),
            "fps_mean": statistics.mean(fps),
            "ratio": min(fps) / FPS,
            "msgs": statistics.mean((b[0] - a[0]) / dt for a, b in zip(c0, c1, strict=True)),
            "kbytes": statistics.mean(
                (b[1] - a[1]) / dt / 1e3 for a, b in zip(c0, c1, strict=True)
            ),
            "cpu_ms": 1e3 * (cpu1 - cpu0) / max(frames, 1),
            "cpu_share": (cpu1 - cpu0) / dt,
        }
    finally:
        for c in clients:
            c.close()
        studio.wait_no_sessions(30)


_RENDER_FRAME_JS = """() => {
  const info = (window.__viserTestpoints || {}).rendererInfo;
  return info && info.render ? info.render.frame : -1;
}"""


def _browser(
    studio: Any, n: int, seconds: float, settings: dict[str, Any]
) -> list[tuple[float, float, float]]:
    """Per Chromium page while the arms play: (animation frames/s its session pushed,
    websocket messages/s the page received, frames/s the page rendered)."""
    from . import browser as br

    with br.chromium_browser() as chromium:
        pages: list[Any] = []
        received: list[list[int]] = []
        try:
            for _ in range(n):
                page = br.new_page(chromium)
                box = [0]
                received.append(box)
                # Playwright sees the page's websocket frames as the browser receives them,
                # whatever thread of the page decodes them.
                page.on(
                    "websocket",
                    lambda ws, box=box: ws.on(
                        "framereceived", lambda _p, box=box: box.__setitem__(0, box[0] + 1)
                    ),
                )
                page.goto(studio.url, timeout=180_000)
                pages.append(page)
            sessions = studio.wait_sessions(n, timeout=180)
            for s in sessions:
                s.apply(settings)
            for s, page in zip(sessions, pages, strict=True):
                s.wait_settled(180)
                br.wait_until_ready(page, timeout_s=300, min_frame=s.frames)
                s.pane("arm").on_reset()
                s.pane("arm").runner.idle(30)
            for s in sessions:
                s.pane("arm").on_play()
            pages[0].wait_for_timeout(500)
            f0 = [s.pane("arm").runner.frames for s in sessions]
            m0 = [box[0] for box in received]
            r0 = [page.evaluate(_RENDER_FRAME_JS) for page in pages]
            t0 = time.perf_counter()
            pages[0].wait_for_timeout(1000.0 * seconds)  # keeps Playwright's events flowing
            dt = time.perf_counter() - t0
            f1 = [s.pane("arm").runner.frames for s in sessions]
            m1 = [box[0] for box in received]
            r1 = [page.evaluate(_RENDER_FRAME_JS) for page in pages]
            for s in sessions:
                s.pane("arm").runner.pause()
            return [
                ((f1[i] - f0[i]) / dt, (m1[i] - m0[i]) / dt, (r1[i] - r0[i]) / dt) for i in range(n)
            ]
        finally:
            for page in pages:
                page.context.close()
            studio.wait_no_sessions(30)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per session count."""
    ap = argparse.ArgumentParser(
        prog="python -m robolab.tools.bench_arm_studio", description=__doc__
    )
    ap.add_argument("--robot", default="panda", help="catalogue robot (default panda)")
    ap.add_argument(
        "--sessions", default="1,4", help="comma-separated session counts (default 1,4)"
    )
    ap.add_argument("--seconds", type=float, default=5.0, help="measuring window per count")
    ap.add_argument(
        "--controller",
        default="computed_torque",
        help="arm controller key: independent_joint, computed_torque or cartesian",
    )
    ap.add_argument(
        "--browser",
        default="",
        help="also count poses applied per second in N Chromium pages, e.g. --browser 1,2 "
        "(headless SwiftShader rendering shares the CPU with the studio)",
    )
    args = ap.parse_args(argv)
    counts = [int(x) for x in args.sessions.split(",") if x.strip()]

    from ..app.arm_runner import FPS
    from ..app.server import Studio

    naive_ms, fast_ms = _baseline(args.robot, 200)
    print(f"robolab live-arm benchmark: {args.robot}, {args.controller}, 1 kHz simulation")
    print(
        f"baseline pose update: ViserUrdf.update_cfg {naive_ms:.3f} ms, RobotView.set_theta "
        f"{fast_ms:.3f} ms (ratio {naive_ms / fast_ms:.1f}x)"
    )
    settings = {"arm_controller": args.controller, "move_time": 10.0, "speed": 1.0}
    studio = Studio(host="127.0.0.1", port=0, robot=args.robot)
    try:
        for n in counts:
            r = _run(studio, n, args.seconds, settings)
            print(
                f"{n:2d} session(s): {r['fps_mean']:5.1f} frames/s per session (slowest "
                f"{r['fps_min']:5.1f}; ratio to the {FPS:g} fps target {r['ratio']:.2f}), "
                f"{r['msgs']:5.1f} messages and {r['kbytes']:6.1f} kB/s per client, "
                f"{r['cpu_ms']:.2f} ms CPU per frame, process CPU {100 * r['cpu_share']:.0f} %"
            )
        for n in [int(x) for x in args.browser.split(",") if x.strip()]:
            rates = _browser(studio, n, args.seconds, settings)
            pushed = min(r[0] for r in rates)
            print(
                f"{n:2d} Chromium page(s): {pushed:5.1f} frames/s pushed per session (ratio "
                f"to the {FPS:g} fps target {pushed / FPS:.2f}), "
                f"{statistics.mean(r[1] for r in rates):5.1f} websocket messages/s received "
                f"per page, {statistics.mean(r[2] for r in rates):5.1f} frames/s rendered per "
                "page (SwiftShader)"
            )
    finally:
        studio.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
