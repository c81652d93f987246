"""``robolab serve``: options, printed addresses, busy port, Ctrl-C, offline page."""

from __future__ import annotations

import re
import signal
import socket
import subprocess
import sys
import urllib.request
from collections.abc import Iterator
from typing import Any

import pytest

from robolab.app.server import Studio, lan_addresses
from robolab.errors import RobotError


def serve(*args: str) -> subprocess.Popen[str]:
    """Start ``python -m robolab serve ARGS`` with line-buffered text output."""
    return subprocess.Popen(
        [sys.executable, "-u", "-m", "robolab", "serve", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


def read_until(proc: subprocess.Popen[str], marker: str) -> list[str]:
    """Lines printed until one contains ``marker`` (the process must print it)."""
    lines: list[str] = []
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line.rstrip("\n"))
        if marker in line:
            return lines
    raise AssertionError(f"{marker!r} never printed; output: {lines}")


@pytest.fixture
def busy_port() -> Iterator[int]:
    """A port some other program listens on."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        s.listen(1)
        yield s.getsockname()[1]


def test_help_explains_every_option() -> None:
    """``robolab serve --help`` names --host, --port, --robot, --lesson with their defaults."""
    out = subprocess.run(
        [sys.executable, "-m", "robolab", "serve", "--help"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    for opt in ("--host", "--port", "--robot", "--lesson", "127.0.0.1", "8080", "single_link"):
        assert opt in out, opt
    assert "Ctrl-C" in out


def test_serve_prints_the_url_and_stops_cleanly_on_ctrl_c() -> None:
    """The command prints an http URL that serves the page, and SIGINT exits with status 0."""
    proc = serve("--port", "0")
    try:
        lines = read_until(proc, "Press Ctrl-C")
        (url,) = re.findall(r"Open (http://127\.0\.0\.1:\d+/)", "\n".join(lines))
        with urllib.request.urlopen(url, timeout=30) as r:
            assert r.status == 200
        proc.send_signal(signal.SIGINT)
        rest, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0
    assert "stopped" in rest
    assert "Traceback" not in rest


def test_busy_port_moves_to_the_next_free_one_and_says_so(busy_port: int) -> None:
    """With the port taken, serve binds another one and prints which."""
    proc = serve("--port", str(busy_port))
    try:
        lines = read_until(proc, "Press Ctrl-C")
        text = "\n".join(lines)
        assert f"port {busy_port} is busy; using port" in text
        (port,) = re.findall(r"Open http://127\.0\.0\.1:(\d+)/", text)
        assert int(port) != busy_port
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    assert proc.returncode == 0


def test_lan_host_prints_what_students_type() -> None:
    """--host 0.0.0.0 prints the LAN addresses (or says there is none)."""
    proc = serve("--host", "0.0.0.0", "--port", "0")
    try:
        text = "\n".join(read_until(proc, "Press Ctrl-C"))
    finally:
        proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=60)
    addrs = lan_addresses()
    if addrs:
        assert "Students on the same network type:" in text
        assert addrs[0] in text
    else:
        assert "No network address found" in text


def test_unknown_robot_is_a_clear_error() -> None:
    """A robot that is neither a known name nor a .urdf file exits 2 with the choices."""
    out = subprocess.run(
        [sys.executable, "-m", "robolab", "serve", "--robot", "nosuch"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2
    assert out.stderr.startswith(
        "robolab serve: unknown robot 'nosuch'; known robots: single_link, planar_2r"
    )
    assert "(or give a path to a .urdf file)" in out.stderr
    with pytest.raises(RobotError, match="does not exist"):
        Studio(port=0, robot="/nonexistent/arm.urdf")


def test_page_and_assets_come_from_the_studio_itself(studio: Any) -> None:
    """The served page references no external script, stylesheet or font (no CDN)."""
    with urllib.request.urlopen(studio.url, timeout=30) as r:
        page = r.read().decode("utf-8", "replace")
    external = re.findall(r"""(?:src|href)\s*=\s*["'](?:https?:)?//""", page)
    assert external == []
    assert studio.port_moved is False
    assert studio.url == f"http://127.0.0.1:{studio.port}/"
