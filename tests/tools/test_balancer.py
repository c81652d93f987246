"""deploy/nginx.conf and deploy/haproxy.cfg: one address in front of two studios.

Each test starts the balancer with the repository's config (ports and the listen address
rewritten to free loopback ones, paths in a temporary prefix, no root) in front of two real
``robolab serve`` processes, then runs ``robolab loadtest --url`` through it: every student
must get answers and both studios must serve students (the balancer names the backend of
each websocket in the X-Robolab-Backend header). Without nginx or HAProxy the tests skip,
unless ROBOLAB_REQUIRE_BALANCER=1 (CI), which turns the skip into a failure.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import socket
import subprocess
import time
import urllib.request
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from robolab.tools import loadtest
from robolab.tools.loadtest import StudioProcess, log_errors

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
NGINX = Path("/usr/sbin/nginx")
HAPROXY = Path("/usr/sbin/haproxy")


def require(binary: Path) -> None:
    """Skip without ``binary``; fail instead when ROBOLAB_REQUIRE_BALANCER=1."""
    if binary.is_file() and os.access(binary, os.X_OK):
        return
    msg = f"{binary} is not installed (apt-get install {binary.name})"
    if os.environ.get("ROBOLAB_REQUIRE_BALANCER", "") not in ("", "0"):
        pytest.fail(f"ROBOLAB_REQUIRE_BALANCER=1 but {msg}", pytrace=False)
    pytest.skip(msg)


def free_port() -> int:
    """A TCP port of 127.0.0.1 nobody listens on now."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def rewrite(text: str, swaps: dict[str, str]) -> str:
    """``text`` with each key replaced by its value; each key must occur exactly once."""
    for old, new in swaps.items():
        assert text.count(old) == 1, f"{old!r} occurs {text.count(old)} times in the config"
        text = text.replace(old, new)
    return text


@pytest.fixture(scope="module")
def studios(tmp_path_factory: pytest.TempPathFactory) -> Iterator[list[StudioProcess]]:
    """Two studios on free loopback ports (their logs are checked for errors at the end)."""
    tmp = tmp_path_factory.mktemp("studios")
    procs = [StudioProcess(tmp / f"studio{i}.log", None, None) for i in (1, 2)]
    try:
        for p in procs:
            p.start(120.0)
        yield procs
    finally:
        codes = [p.stop() for p in procs]
    assert codes == [0, 0]
    assert [log_errors(p.log_path) for p in procs] == [[], []]


def wait_serving(url: str, proc: subprocess.Popen[bytes], log: Path) -> None:
    """Block until ``url`` answers through the balancer (its backends are already up)."""
    deadline = time.monotonic() + 60.0
    while True:
        if proc.poll() is not None:
            pytest.fail(f"the balancer exited with {proc.returncode}: {log.read_text()}")
        try:
            with urllib.request.urlopen(url, timeout=5.0) as r:
                if r.status == 200:
                    return
        except OSError:
            pass
        if time.monotonic() > deadline:
            pytest.fail(f"the balancer at {url} did not answer within 60 s: {log.read_text()}")
        time.sleep(0.2)


@contextlib.contextmanager
def running(cmd: list[str], log: Path) -> Iterator[subprocess.Popen[bytes]]:
    """Run ``cmd`` (output to ``log``) and terminate it afterwards."""
    with open(log, "wb") as out:
        proc = subprocess.Popen(cmd, stdin=subprocess.DEVNULL, stdout=out, stderr=out)
    try:
        yield proc
    finally:
        proc.terminate()
        try:
            proc.wait(20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def run_through(url: str, tmp: Path) -> dict[str, Any]:
    """``robolab loadtest --url URL`` with 4 students for 3 s; its --json figures."""
    p = argparse.ArgumentParser()
    loadtest.add_arguments(p)
    out = tmp / "figures.json"
    argv = ["--url", url, "--clients", "4", "--seconds", "3", "--json", str(out)]
    with contextlib.redirect_stdout(io.StringIO()):
        assert loadtest.run(p.parse_args(argv)) == 0
    return dict(json.loads(out.read_text())["figures"])


def assert_balanced(fig: dict[str, Any], backends: set[str]) -> None:
    """Every student got answers; the students went to exactly ``backends``, each used."""
    assert fig["connected"] == 4 and fig["errors"] == []
    got = [(s["edits_sent"], s["never_answered"], s["last_ok"]) for s in fig["per_student"]]
    assert got == [(60, 0, True)] * 4, fig["per_student"]
    assert set(fig["backends"]) == backends
    assert sum(fig["backends"].values()) == 4


def test_nginx_balances_websockets_over_two_studios(
    studios: list[StudioProcess], tmp_path: Path
) -> None:
    """Through deploy/nginx.conf, 4 students get answers and both studios serve some."""
    require(NGINX)
    front = free_port()
    a, b = studios[0].port_bound, studios[1].port_bound
    conf = rewrite(
        (DEPLOY / "nginx.conf").read_text(),
        {
            "listen 8080;": f"listen 127.0.0.1:{front};",
            "server 127.0.0.1:8081;": f"server 127.0.0.1:{a};",
            "server 127.0.0.1:8082;": f"server 127.0.0.1:{b};",
        },
    )
    (tmp_path / "logs").mkdir()
    (tmp_path / "tmp").mkdir()
    (tmp_path / "nginx.conf").write_text(conf)
    cmd = [
        str(NGINX),
        "-p",
        str(tmp_path),
        "-c",
        str(tmp_path / "nginx.conf"),
        "-e",
        str(tmp_path / "logs" / "error.log"),
        "-g",
        f"daemon off; pid {tmp_path / 'nginx.pid'};",
    ]
    url = f"http://127.0.0.1:{front}/"
    with running(cmd, tmp_path / "nginx.out") as proc:
        wait_serving(url, proc, tmp_path / "logs" / "error.log")
        fig = run_through(url, tmp_path)
    assert_balanced(fig, {f"127.0.0.1:{a}", f"127.0.0.1:{b}"})


def test_haproxy_balances_websockets_over_two_studios(
    studios: list[StudioProcess], tmp_path: Path
) -> None:
    """Through deploy/haproxy.cfg, 4 students get answers and both studios serve some."""
    require(HAPROXY)
    front = free_port()
    a, b = studios[0].port_bound, studios[1].port_bound
    cfg = rewrite(
        (DEPLOY / "haproxy.cfg").read_text(),
        {
            "bind :8080": f"bind 127.0.0.1:{front}",
            "127.0.0.1:8081": f"127.0.0.1:{a}",
            "127.0.0.1:8082": f"127.0.0.1:{b}",
        },
    )
    (tmp_path / "haproxy.cfg").write_text(cfg)
    check = subprocess.run(
        [str(HAPROXY), "-c", "-f", str(tmp_path / "haproxy.cfg")], capture_output=True
    )
    assert check.returncode == 0, check.stdout + check.stderr
    cmd = [str(HAPROXY), "-f", str(tmp_path / "haproxy.cfg"), "-db"]
    url = f"http://127.0.0.1:{front}/"
    with running(cmd, tmp_path / "haproxy.out") as proc:
        wait_serving(url, proc, tmp_path / "haproxy.out")
        fig = run_through(url, tmp_path)
    assert_balanced(fig, {"studio1", "studio2"})


def test_a_missing_balancer_skips_or_fails_as_ci_asks(monkeypatch: pytest.MonkeyPatch) -> None:
    """Without the binary: skip; with ROBOLAB_REQUIRE_BALANCER=1: fail, naming the package."""
    missing = Path("/nonexistent/sbin/nginx")
    monkeypatch.delenv("ROBOLAB_REQUIRE_BALANCER", raising=False)
    with pytest.raises(pytest.skip.Exception, match=r"^/nonexistent/sbin/nginx is not installed"):
        require(missing)
    monkeypatch.setenv("ROBOLAB_REQUIRE_BALANCER", "1")
    with pytest.raises(pytest.fail.Exception) as info:
        require(missing)
    assert str(info.value) == (
        "ROBOLAB_REQUIRE_BALANCER=1 but /nonexistent/sbin/nginx is not installed "
        "(apt-get install nginx)"
    )
