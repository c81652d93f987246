"""``robolab shot``: options, --set checking, and the PNG it saves (compared with baselines)."""

from __future__ import annotations

import io
import os
import subprocess
import sys
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stdout
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import viser
from PIL import Image

from robolab.app.model import DEFAULTS
from robolab.app.scene import resolve_robot
from robolab.app.session import Session
from robolab.errors import ParameterError, RobotError
from robolab.lessons import LessonError
from robolab.tools import browser as br
from robolab.tools import shot

BASELINES = Path(__file__).resolve().parent / "baselines"
MAGENTA = (255, 0, 255)
"""Mask colour of the baselines (see test_visual.MASK_COLOR)."""


def run_cli(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """``python -m robolab shot ARGS`` as a user runs it."""
    return subprocess.run(
        [sys.executable, "-m", "robolab", "shot", *args],
        capture_output=True,
        text=True,
        timeout=600,
        env=env,
    )


def check_like_baseline(png: Path, name: str, failure_dir: Any) -> br.ImageDiff:
    """The shot differs from baseline ``name`` in at most 2 % of its pixels, once the
    baseline's masked (magenta) regions are painted over the shot too (on failure the shot,
    baseline and diff go to the test's artefact folder)."""
    expected = Image.open(BASELINES / f"{name}.png").convert("RGB")
    actual = Image.open(png).convert("RGB")
    assert actual.size == expected.size
    masked = np.all(np.asarray(expected) == MAGENTA, axis=2)
    assert masked.any(), "the baseline has no masked status line"
    actual.paste(MAGENTA, mask=Image.fromarray(masked.astype(np.uint8) * 255))
    diff = br.compare_images(actual, expected, pixel_threshold=16)
    if diff.fraction > 0.02:
        d = failure_dir()
        actual.save(d / "actual.png")
        expected.save(d / "expected.png")
        diff.diff_image.save(d / "diff.png")
        pytest.fail(
            f"{100 * diff.fraction:.2f} % of pixels differ from baseline {name} (budget 2 %); "
            f"see {d}. After an intended change of the studio's look refresh the baselines: "
            "ROBOLAB_UPDATE_BASELINES=1 bash scripts/test.sh -m browser -k visual"
        )
    return diff


# -- options (no browser) ---------------------------------------------------------------------


def test_parse_size_reads_width_by_height() -> None:
    """'1280x800' and '640 X 480' are (width, height) in pixels."""
    assert shot.parse_size("1280x800") == (1280, 800)
    assert shot.parse_size("640 X 480") == (640, 480)


@pytest.mark.parametrize("text", ["1280", "1280x", "x800", "-1x800", "12x800", "1280x99999", "a"])
def test_parse_size_rejects_malformed_or_out_of_range(text: str) -> None:
    """A size that is not WIDTHxHEIGHT within the limits is refused with the form."""
    with pytest.raises(ParameterError) as exc:
        shot.parse_size(text)
    assert str(exc.value) == (
        "--size must be WIDTHxHEIGHT in pixels, width 320..7680 and height 240..4320, e.g. "
        f"1280x800 (got {text!r})"
    )


def test_parse_value_reads_booleans_numbers_and_text() -> None:
    """Booleans and numbers are recognised; anything else stays text; nothing is evaluated."""
    assert shot.parse_value("true") is True
    assert shot.parse_value("Off") is False
    assert shot.parse_value("1e-3") == 1e-3
    assert shot.parse_value(" 12 ") == 12.0
    assert shot.parse_value("__import__('os')") == "__import__('os')"


def test_parse_sets_rejects_unknown_names_listing_the_valid_ones() -> None:
    """An unknown --set name gets a message naming every studio input."""
    with pytest.raises(ParameterError) as exc:
        shot.parse_sets(["Kp=2", "Kx=1"])
    names = shot.input_names()
    assert names[: len(DEFAULTS)] == tuple(DEFAULTS)
    assert str(exc.value) == f"unknown input 'Kx' for --set; valid names: {', '.join(names)}"
    with pytest.raises(ParameterError) as exc:
        shot.parse_sets(["Kp"])
    assert str(exc.value) == "--set wants NAME=VALUE (got 'Kp')"
    assert shot.parse_sets(["Kp=2", "Kp= 3 "]) == {"Kp": "3"}


def test_cli_unknown_set_name_exits_2_with_the_valid_names(tmp_path: Path) -> None:
    """`robolab shot --set Kx=1` exits 2 before starting anything and lists valid names."""
    r = run_cli("--set", "Kx=1", "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2
    assert f"valid names: {', '.join(shot.input_names())}" in r.stderr
    assert not (tmp_path / "x.png").exists()


def test_cli_bad_size_exits_2(tmp_path: Path) -> None:
    """A malformed --size exits 2 with the expected form."""
    r = run_cli("--size", "big", "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2
    assert "robolab shot: --size must be WIDTHxHEIGHT in pixels" in r.stderr


def test_cli_without_chromium_says_how_to_install_it(tmp_path: Path) -> None:
    """With no chromium on PATH, shot exits 2 and names `apt-get install chromium`."""
    env = {**os.environ, "PATH": str(Path(sys.executable).parent)}
    r = run_cli("--out", str(tmp_path / "x.png"), env=env)
    assert r.returncode == 2
    assert r.stderr.strip() == f"robolab shot: {br.INSTALL_HINT}"


@contextmanager
def headless_session(robot: str) -> Iterator[Session]:
    """A studio session on a real ViserServer (no browser): the widgets --set is checked on."""
    with redirect_stdout(io.StringIO()):  # viser's banner
        server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    s = Session(server, robot=resolve_robot(robot), name="shot-test")
    try:
        yield s
    finally:
        s.close()
        with redirect_stdout(io.StringIO()):
            server.stop()


@pytest.fixture
def session() -> Iterator[Session]:
    """A single_link session (single-joint panels only)."""
    with headless_session("single_link") as s:
        yield s


@pytest.fixture
def arm_session() -> Iterator[Session]:
    """A planar_2r session (single-joint and multi-joint panels)."""
    with headless_session("planar_2r") as s:
        yield s


@pytest.mark.parametrize(
    ("values", "message"),
    [
        ({"overshoot_pct": "80"}, "overshoot must be a finite number in (0, 60] % (got 80)"),
        (
            {"overshoot_pct": "lots"},
            "overshoot must be a finite number in (0, 60] % (got 'lots')",
        ),
        ({"full": "maybe"}, "full must be true or false (got 'maybe')"),
        (
            {"controller": "PIDX"},
            "controller must be one of P, PD, PID (got 'PIDX')",
        ),
        (
            {"Kp": "2"},
            "Kp is designed from the specs in gain mode 'from specs'; add --set "
            "gain_mode=manual to type the gains",
        ),
        (
            {"arm_controller": "computed_torque"},
            "input 'arm_controller' belongs to the multi-joint panels: use a robot with two "
            "or more joints (e.g. --robot planar_2r)",
        ),
    ],
)
def test_set_values_are_checked_against_the_widgets(
    session: Session, values: dict[str, str], message: str
) -> None:
    """A --set value outside its widget's range or options is refused by name."""
    with pytest.raises(ParameterError) as exc:
        shot.typed_values(session, values)
    assert str(exc.value) == message


def test_set_values_are_typed_for_the_session(session: Session) -> None:
    """Numbers, booleans, option prefixes and preset keys become the inputs' values."""
    typed = shot.typed_values(
        session,
        {
            "overshoot_pct": "10",
            "full": "no",
            "preset": "ctms",
            "gain_mode": "manual",
            "Kp": "2.5",
            "p_match": "zeta",
        },
    )
    assert typed == {
        "preset": "ctms",
        "gain_mode": "manual",
        "overshoot_pct": 10.0,
        "full": False,
        "Kp": "2.5",
        "p_match": "zeta_d",
    }
    shot.apply_values(session, {"overshoot_pct": "10", "gain_mode": "manual", "Kp": "2.5"})
    assert session.wait_settled(30)
    v = session.values()
    assert (v["overshoot_pct"], v["gain_mode"], v["Kp"]) == (10.0, "manual", "2.5")
    assert session.last_frame is not None and session.last_frame.gains.Kp == 2.5


def test_arm_values_are_checked_on_a_multi_joint_robot(arm_session: Session) -> None:
    """On planar_2r the arm inputs are known: keys become labels, joint 3 does not exist."""
    typed = shot.typed_values(
        arm_session, {"arm_controller": "computed_torque", "move_time": "3", "target_1": "45"}
    )
    assert typed == {"arm_controller": "computed_torque", "move_time": 3.0, "target_1": 45.0}
    with pytest.raises(ParameterError) as exc:
        shot.typed_values(arm_session, {"target_3": "10"})
    assert str(exc.value) == "input 'target_3' is not in this studio's panels"
    with pytest.raises(ParameterError) as exc:
        shot.typed_values(arm_session, {"arm_controller": "foo"})
    assert str(exc.value).startswith("arm controller must be one of: Independent joint")
    assert str(exc.value).endswith(" (got 'foo')")


# -- pictures (browser) -----------------------------------------------------------------------


@pytest.mark.browser
def test_cli_saves_the_studio_as_in_the_baseline(
    chromium: Any, tmp_path: Path, failure_dir: Any
) -> None:
    """`robolab shot --out F.png` exits 0 and saves the default studio (plots, robot)."""
    out = tmp_path / "studio.png"
    r = run_cli("--out", str(out))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"robolab shot: saved {out} (1280x800, ready in ")
    assert Image.open(out).size == (1280, 800)
    check_like_baseline(out, "studio_single_link_pd", failure_dir)


@pytest.mark.browser
def test_cli_bad_set_value_exits_2(chromium: Any, tmp_path: Path) -> None:
    """An out-of-range --set value exits 2 with the range, and no PNG is written."""
    out = tmp_path / "x.png"
    r = run_cli("--set", "overshoot_pct=80", "--out", str(out))
    assert r.returncode == 2
    assert r.stderr.strip() == (
        "robolab shot: overshoot must be a finite number in (0, 60] % (got 80)"
    )
    assert not out.exists()


@pytest.mark.browser
def test_take_shot_applies_robot_and_controller(
    chromium: Any, tmp_path: Path, failure_dir: Any
) -> None:
    """A planar_2r PID shot shows that design, as its baseline does."""
    out = tmp_path / "sub" / "pid.png"
    result = shot.take_shot(out, robot="planar_2r", values={"controller": "PID"}, browser=chromium)
    assert result.path == out and out.is_file()
    assert result.values["controller"] == "PID"
    assert result.errors == {}
    assert result.readiness.state == "ready"
    assert result.readiness.locus_points > 0
    assert result.readiness.time_plot_points.get("Step response", 0) > 50
    assert result.readiness.robot_meshes > 0
    check_like_baseline(out, "studio_planar_2r_pid", failure_dir)


@pytest.mark.parametrize(
    ("kwargs", "error", "message"),
    [
        ({"step": 2}, ParameterError, "--step and --solved need --lesson ID"),
        ({"solved": True}, ParameterError, "--step and --solved need --lesson ID"),
        (
            {"lesson": "pd-zero", "step": 6},
            ParameterError,
            "--step must be in 1..5 for lesson 'pd-zero' (got 6)",
        ),
        ({"lesson": "pd-zero", "step": 0}, ParameterError, "--step must be in 1..5"),
        ({"lesson": "nosuch"}, LessonError, "no lesson 'nosuch'; lessons: motor-model, "),
    ],
)
def test_take_shot_checks_lesson_and_step_before_any_browser(
    tmp_path: Path, kwargs: dict[str, Any], error: type[Exception], message: str
) -> None:
    """A bad --lesson / --step / --solved raises its message before Chromium is needed."""
    with pytest.raises(error) as exc:
        shot.take_shot(tmp_path / "x.png", **kwargs)
    assert str(exc.value).startswith(message)
    assert not (tmp_path / "x.png").exists()


def test_cli_unknown_lesson_exits_2_listing_the_lessons(tmp_path: Path) -> None:
    """`robolab shot --lesson nosuch` exits 2 and names the lessons that exist."""
    r = run_cli("--lesson", "nosuch", "--out", str(tmp_path / "x.png"))
    assert r.returncode == 2
    assert r.stderr.startswith("robolab shot: no lesson 'nosuch'; lessons: motor-model, specs")


@pytest.mark.browser
def test_take_shot_opens_a_lesson_step_as_a_student_reaches_it(
    chromium: Any, tmp_path: Path
) -> None:
    """--lesson pd-zero --step 2 --solved replays step 1's solution, then solves step 2."""
    out = tmp_path / "lesson.png"
    result = shot.take_shot(out, lesson="pd-zero", step=2, solved=True, browser=chromium)
    assert out.is_file() and Image.open(out).size == br.DEFAULT_SIZE
    assert result.values["controller"] == "PD"  # step 1's solution
    assert float(result.values["settling_time"]) == 3.0  # step 2's solution
    assert result.readiness.state == "ready"
    unsolved = shot.take_shot(out, lesson="pd-zero", step=2, browser=chromium)
    assert unsolved.values["controller"] == "PD"
    assert float(unsolved.values["settling_time"]) == 1.0  # step 2 opens at the 1 s spec


@pytest.mark.browser
def test_take_shot_reports_the_arm_panels_messages(chromium: Any, tmp_path: Path) -> None:
    """A bad arm input is saved as shown, and its arm-panel message is in ShotResult.errors."""
    out = tmp_path / "arm.png"
    result = shot.take_shot(out, robot="planar_2r", values={"gear_ratio": "0.5"}, browser=chromium)
    assert out.is_file()
    assert result.errors == {"arm": "gear ratio N must be a finite number in [1, 100000] (got 0.5)"}


@pytest.mark.browser
def test_take_shot_refuses_an_unknown_robot(chromium: Any, tmp_path: Path) -> None:
    """An unknown --robot is a RobotError naming the catalogue, before any page opens."""
    with pytest.raises(RobotError) as exc:
        shot.take_shot(tmp_path / "x.png", robot="nosuch", browser=chromium)
    assert "nosuch" in str(exc.value) and "single_link" in str(exc.value)
    assert not (tmp_path / "x.png").exists()
