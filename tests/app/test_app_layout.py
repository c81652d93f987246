"""Layout per window, chart styles, colour-vision checks, the View pane and serve's browser.

The colour checks simulate protanopia, deuteranopia and tritanopia with the Machado, Oliveira
and Fernandes (2009) matrices at severity 1 (applied to linear sRGB) and measure CIEDE2000
distances (Sharma, Wu and Dalal 2005) between every two colours a chart shows together.
Measured (this file's figures, asserted below): the normal palette's five roles are at least
18.5 apart (tritanopia: response vs spec), presentation mode's at least 16.3 (tritanopia:
limit vs saturation); the arm chart's six joint colours at least 18.4 (both styles); the
former palette was 1.3 apart under protanopia (spec vs saturation).
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from robolab.app import plots
from robolab.app.layout import (
    CANVAS_SHARE,
    LEFT_MIN,
    PHONE_MAX_WIDTH,
    RIGHT_MIN,
    Viewport,
    layout_for,
)
from robolab.app.panes.arm_widgets import ARM_Y_LABEL, chart_axes, chart_series
from robolab.app.panes.view import css, page_html, parse_viewport
from robolab.app.serve_cmd import browser_decision, is_loopback, present_url

# -- colour vision ---------------------------------------------------------------------------

MACHADO = {
    "normal": np.eye(3),
    "protanopia": np.array(
        [[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
         [-0.003882, -0.048116, 1.051998]]
    ),
    "deuteranopia": np.array(
        [[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
         [-0.011820, 0.042940, 0.968881]]
    ),
    "tritanopia": np.array(
        [[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
         [0.004733, 0.691367, 0.303900]]
    ),
}  # fmt: skip


def _linear(hex_colour: str) -> np.ndarray:
    h = hex_colour.lstrip("#")
    c = np.array([int(h[i : i + 2], 16) for i in (0, 2, 4)]) / 255.0
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def _lab(rgb_linear: np.ndarray) -> tuple[float, float, float]:
    m = np.array(
        [[0.4124564, 0.3575761, 0.1804375], [0.2126729, 0.7151522, 0.0721750],
         [0.0193339, 0.1191920, 0.9503041]]
    )  # fmt: skip
    t = (m @ rgb_linear) / np.array([0.95047, 1.0, 1.08883])
    f = np.where(t > (6 / 29) ** 3, np.cbrt(t), t / (3 * (6 / 29) ** 2) + 4 / 29)
    return float(116 * f[1] - 16), float(500 * (f[0] - f[1])), float(200 * (f[1] - f[2]))


def ciede2000(lab1: tuple[float, float, float], lab2: tuple[float, float, float]) -> float:
    """CIEDE2000 colour difference (kL = kC = kH = 1)."""
    (l1, a1, b1), (l2, a2, b2) = lab1, lab2
    cb = (math.hypot(a1, b1) + math.hypot(a2, b2)) / 2
    g = 0.5 * (1 - math.sqrt(cb**7 / (cb**7 + 25**7)))
    a1p, a2p = (1 + g) * a1, (1 + g) * a2
    c1p, c2p = math.hypot(a1p, b1), math.hypot(a2p, b2)
    h1p = math.degrees(math.atan2(b1, a1p)) % 360
    h2p = math.degrees(math.atan2(b2, a2p)) % 360
    dh = 0.0 if c1p * c2p == 0 else h2p - h1p
    dh = dh - 360 if dh > 180 else dh + 360 if dh < -180 else dh
    dhp = 2 * math.sqrt(c1p * c2p) * math.sin(math.radians(dh / 2))
    lbp, cbp = (l1 + l2) / 2, (c1p + c2p) / 2
    if c1p * c2p == 0:
        hbp = h1p + h2p
    elif abs(h1p - h2p) <= 180:
        hbp = (h1p + h2p) / 2
    else:
        hbp = (h1p + h2p + 360) / 2 if h1p + h2p < 360 else (h1p + h2p - 360) / 2
    t = (
        1
        - 0.17 * math.cos(math.radians(hbp - 30))
        + 0.24 * math.cos(math.radians(2 * hbp))
        + 0.32 * math.cos(math.radians(3 * hbp + 6))
        - 0.20 * math.cos(math.radians(4 * hbp - 63))
    )
    rc = 2 * math.sqrt(cbp**7 / (cbp**7 + 25**7))
    sl = 1 + 0.015 * (lbp - 50) ** 2 / math.sqrt(20 + (lbp - 50) ** 2)
    sc, sh = 1 + 0.045 * cbp, 1 + 0.015 * cbp * t
    rt = -math.sin(math.radians(60 * math.exp(-(((hbp - 275) / 25) ** 2)))) * rc
    dl, dc = (l2 - l1) / sl, (c2p - c1p) / sc
    return math.sqrt(dl**2 + dc**2 + (dhp / sh) ** 2 + rt * dc * (dhp / sh))


def min_distance(colours: list[str]) -> tuple[float, str]:
    """Smallest CIEDE2000 distance of any two ``colours`` under any simulated vision."""
    best = (math.inf, "")
    for vision, m in MACHADO.items():
        labs = [_lab(np.clip(m @ _linear(c), 0, 1)) for c in colours]
        for i, j in itertools.combinations(range(len(colours)), 2):
            d = ciede2000(labs[i], labs[j])
            if d < best[0]:
                best = (d, f"{vision}: {colours[i]} vs {colours[j]}")
    return best


def contrast_on_white(hex_colour: str) -> float:
    """WCAG contrast ratio of ``hex_colour`` against white."""
    y = float(np.array([0.2126, 0.7152, 0.0722]) @ _linear(hex_colour))
    return 1.05 / (y + 0.05)


@pytest.mark.parametrize(
    ("lab1", "lab2", "expected"),
    [
        ((50.0, 2.6772, -79.7751), (50.0, 0.0, -82.7485), 2.0425),
        ((50.0, 2.5, 0.0), (50.0, 0.0, -2.5), 4.3065),
        ((60.2574, -34.0099, 36.2677), (60.4626, -34.1751, 39.4387), 1.2644),
        ((22.7233, 20.0904, -46.694), (23.0331, 14.973, -42.5619), 2.0373),
    ],
)
def test_ciede2000_matches_sharmas_published_pairs(lab1, lab2, expected) -> None:
    """The CIEDE2000 used here gives Sharma, Wu and Dalal's published test values."""
    assert ciede2000(lab1, lab2) == pytest.approx(expected, abs=1e-4)


@pytest.mark.parametrize(
    ("palette", "floor"), [(plots.NORMAL_PALETTE, 18.5), (plots.PRESENT_PALETTE, 16.3)]
)
def test_role_colours_stay_apart_under_colour_vision_deficiencies(palette, floor) -> None:
    """Every two role colours are >= 15 CIEDE2000 apart under protan/deutan/tritanopia."""
    d, where = min_distance(list(palette.roles.values()))
    print(f"\nroles: min CIEDE2000 {d:.1f} ({where})")
    assert d >= 15.0
    assert d == pytest.approx(floor, abs=0.05)


@pytest.mark.parametrize(
    ("palette", "floor"), [(plots.NORMAL_PALETTE, 18.4), (plots.PRESENT_PALETTE, 18.4)]
)
def test_joint_colours_stay_apart_and_repeat_dashed(palette, floor) -> None:
    """The arm chart's joint colours are >= 15 apart; the seventh series on is dashed."""
    d, where = min_distance(list(palette.joints))
    print(f"\njoints: min CIEDE2000 {d:.1f} ({where})")
    assert d >= 15.0
    assert d == pytest.approx(floor, abs=0.05)
    series = chart_series(tuple(f"j{i}" for i in range(12)))
    assert [s.get("dash") for s in series[1:7]] == [None] * 6
    assert [s.get("dash") for s in series[7:]] == [[6, 3]] * 6


def test_the_former_palette_failed_protanopia() -> None:
    """The colours before issue 15 were 1.3 apart under protanopia (why they changed)."""
    d, where = min_distance(["#1f5fbf", "#7f7f7f", "#2ca02c", "#d62728", "#ff7f0e"])
    assert d < 2.0 and where.startswith("protanopia")


def test_presentation_colours_contrast_with_white() -> None:
    """Presentation mode's role colours reach 3:1 against the white plot."""
    ratios = {k: contrast_on_white(v) for k, v in plots.PRESENT_PALETTE.roles.items()}
    assert min(ratios.values()) >= 3.0, ratios


# -- layout ----------------------------------------------------------------------------------


def _fits_height(lay) -> float:
    """Bottom of the step response's legend in the Design panel [CSS px] (layout model)."""
    s = lay.font_scale
    return 52 * s + lay.locus_height + 12 + lay.chart_height + 84 * s


def test_1366x768_puts_locus_and_step_on_one_screen() -> None:
    """At 1366x768 both panels dock side by side and the locus and step fit 768 px."""
    lay = layout_for(Viewport(1366, 768))
    assert (lay.mode, lay.left_width, lay.right_width) == ("side", 392, 510)
    assert _fits_height(lay) <= 768
    assert lay.canvas_width >= 1366 * CANVAS_SHARE


def test_1024x768_keeps_a_third_for_the_3d_view() -> None:
    """At 1024x768 the panels shrink so the 3D view keeps at least a third of the width."""
    lay = layout_for(Viewport(1024, 768))
    assert lay.mode == "side"
    assert lay.canvas_width == 1024 - lay.left_width - lay.right_width - 8
    assert lay.canvas_width >= 1024 / 3
    assert lay.left_width >= LEFT_MIN and lay.right_width >= RIGHT_MIN
    assert _fits_height(lay) <= 768


def test_a_phone_gets_one_column() -> None:
    """At 390x844 (and up to viser's 576 px breakpoint) the page is one column."""
    lay = layout_for(Viewport(390, 844))
    assert lay.mode == "phone" and lay.design_expanded
    assert lay.chart_width == 390 - 22 and lay.canvas_height == pytest.approx(0.6 * 844)
    assert layout_for(Viewport(PHONE_MAX_WIDTH, 800)).mode == "phone"
    assert layout_for(Viewport(PHONE_MAX_WIDTH + 1, 800)).mode == "column"


def test_a_narrow_window_stacks_the_design_panel_under_the_controls() -> None:
    """Between the phone and about 975 px the Design panel docks under the controls."""
    lay = layout_for(Viewport(800, 600))
    assert (lay.mode, lay.left_width) == ("column", 400)
    assert lay.canvas_width == 396
    assert layout_for(Viewport(970, 700)).mode == "column"
    assert layout_for(Viewport(980, 700)).mode == "side"


def test_wide_windows_keep_the_ideal_widths_and_presentation_grows_them() -> None:
    """At 1920x1080 the panels are 400 and 520 px; presentation mode's 500 and 650."""
    normal, present = layout_for(Viewport(1920, 1080)), layout_for(Viewport(1920, 1080), True)
    assert (normal.left_width, normal.right_width) == (400, 520)
    assert (present.left_width, present.right_width, present.font_scale) == (500, 650, 1.25)
    assert present.canvas_width >= 1920 / 3


@pytest.mark.parametrize("w", [0.0, -5.0, math.nan, math.inf])
def test_a_bad_window_size_is_refused(w: float) -> None:
    """A window size that is not a finite positive number raises a ValueError naming it."""
    with pytest.raises(ValueError, match=r"^viewport width must be a finite number > 0"):
        layout_for(Viewport(w, 700))


# -- axis sizes ------------------------------------------------------------------------------


def test_uplot_y_axis_holds_the_arm_errors_negative_labels() -> None:
    """Data in [-0.012, 0.006] (the issue's chart) get an axis wider than '-0.014' + tick."""
    labels = plots.axis_labels(
        -0.012, 0.006, pad=0.1, max_ticks=20, mantissas=(1, 2, 2.5, 5, 10), max_decimals=3,
        minus="-", group=True,
    )  # fmt: skip
    assert labels == ["-0.014", "0.008"]
    size = plots.uplot_y_size(-0.012, 0.006, plots.NORMAL)
    assert size >= plots.label_width("-0.005", 12) + 15
    assert size == 60


def test_uplot_y_axis_grows_for_long_and_presentation_labels() -> None:
    """Thousands and presentation type widen the y axis; a 0..1.2 response stays narrow."""
    assert plots.uplot_y_size(0.0, 1.2, plots.NORMAL) == 44
    assert plots.uplot_y_size(-1500.0, 12.0, plots.NORMAL) == 60
    assert plots.uplot_y_size(0.0, 1.2, plots.PRESENT) > plots.uplot_y_size(0.0, 1.2, plots.NORMAL)


def test_the_arm_chart_axis_holds_seven_characters() -> None:
    """The tracking-error chart's y axis holds '-88,888' (and so '-0.005') plus the tick."""
    for style in (plots.NORMAL, plots.PRESENT):
        _x, y = chart_axes(style)
        assert y["size"] >= plots.label_width(ARM_Y_LABEL, style.font_px) + 15


def test_locus_margin_holds_its_y_labels_and_title() -> None:
    """The locus's left margin holds the longest y label (U+2212 minus) and the title."""
    small = plots.locus_margins((-7.0, 1.0), (-5.0, 5.0), plots.NORMAL)
    big = plots.locus_margins((-2000.0, 100.0), (-1500.0, 1500.0), plots.NORMAL)
    assert big["l"] >= plots.label_width("\u22121600", 12) + 30
    assert big["l"] > small["l"] and big["r"] > small["r"]


def test_presentation_restyles_the_locus_without_touching_its_data() -> None:
    """restyle_locus keeps every trace's x and y and thickens lines and markers."""
    from robolab.app.model import DEFAULTS, compute_single

    frame = compute_single(dict(DEFAULTS))
    fig = frame.locus
    out = plots.restyle_locus(fig, plots.PRESENT)
    assert plots.restyle_locus(fig, plots.NORMAL) is fig
    for a, b in zip(fig["data"], out["data"], strict=True):
        assert np.array_equal(np.asarray(a["x"], float), np.asarray(b["x"], float), equal_nan=True)
        assert np.array_equal(np.asarray(a["y"], float), np.asarray(b["y"], float), equal_nan=True)
    widths = {t["line"]["width"] for t in out["data"] if t.get("mode") == "lines"}
    assert plots.PRESENT.line in widths
    assert out["layout"]["xaxis"]["tickfont"]["size"] == plots.PRESENT.font_px
    json.loads(out.to_json())


def test_presentation_series_are_thicker_and_keep_the_order() -> None:
    """The step chart's series in presentation mode: same labels, thicker, larger markers."""
    normal, present = plots.step_series(plots.NORMAL), plots.step_series(plots.PRESENT)
    assert [s["label"] for s in normal] == [s["label"] for s in present]
    assert present[2]["width"] == 4.0 and normal[2]["width"] == 2.0
    assert present[7]["points"]["size"] == 14.0
    assert plots.STEP_SERIES == normal


# -- the View pane's page side ---------------------------------------------------------------


def test_parse_viewport_reads_the_page_report_and_the_url_flag() -> None:
    """A report gives the window and the ?present flag; malformed ones give nothing."""
    ok = json.dumps({"w": 1366, "h": 768, "dpr": 2, "q": "?present=1", "t": 1})
    assert parse_viewport(ok) == (Viewport(1366.0, 768.0, 2.0), True)
    assert parse_viewport(json.dumps({"w": 390, "h": 844, "q": ""})) == (
        Viewport(390.0, 844.0, 1.0),
        None,
    )
    assert parse_viewport(json.dumps({"w": 390, "h": 844, "q": "?present=0"}))[1] is False
    for bad in (None, "", "[1]", "{", json.dumps({"w": 50, "h": 800}), "x" * 2000,
                json.dumps({"w": True, "h": 800}), json.dumps({"w": 1e9, "h": 800})):  # fmt: skip
        assert parse_viewport(bad) == (None, None)


def test_page_html_carries_the_style_sheet_and_a_quote_free_script() -> None:
    """The element holds the disabled style sheet and a script with the tab's key."""
    html = page_html("abc123", present=True)
    script = html.split('onerror="', 1)[1].rsplit('"', 1)[0]
    assert '"' not in script and "&" not in script
    assert "P = 'viser-user:robolab-view-', K = P + 'abc123'" in script
    assert '<style media="not all" data-robolab-view>' in html
    assert "font-size: 125%" in css(True) and "font-size: 125%" not in css(False)
    assert "@media (max-width: 36em)" in css(False)
    with pytest.raises(ValueError, match="token must be letters and digits"):
        page_html("a'b", present=False)


# -- robolab serve opens a browser -----------------------------------------------------------


def test_serve_opens_a_browser_only_from_a_desktop_terminal_on_loopback() -> None:
    """The browser opens for a loopback host from a terminal with a display, else never."""
    env = {"DISPLAY": ":0"}
    assert browser_decision(None, "127.0.0.1", tty=True, platform="linux", environ=env) == (
        True,
        "",
    )
    cases = [
        ((False, "127.0.0.1", True, "linux", env), "--no-browser"),
        ((True, "0.0.0.0", True, "linux", env), "--host 0.0.0.0 is not this machine only"),
        ((True, "127.0.0.1", False, "linux", env), "the output is not a terminal"),
        ((None, "localhost", True, "linux", {**env, "CI": "true"}), "CI is set"),
        ((True, "::1", True, "linux", {}), "no display (DISPLAY and WAYLAND_DISPLAY are unset)"),
    ]
    for (wanted, host, tty, platform, environ), why in cases:
        assert browser_decision(wanted, host, tty=tty, platform=platform, environ=environ) == (
            False,
            why,
        )
    assert browser_decision(None, "127.0.0.1", tty=True, platform="darwin", environ={})[0]
    assert browser_decision(
        None, "::1", tty=True, platform="linux", environ={"WAYLAND_DISPLAY": "w"}
    )[0]
    assert is_loopback("127.0.0.2") and not is_loopback("192.168.1.5")
    assert present_url("http://127.0.0.1:8080/") == "http://127.0.0.1:8080/?present=1"


def test_serve_parses_present_show_and_no_browser() -> None:
    """--present, --show and --no-browser parse; --show with --no-browser is refused."""
    import argparse

    from robolab.app.serve_cmd import add_arguments

    parser = argparse.ArgumentParser(prog="robolab serve")
    add_arguments(parser)
    a = parser.parse_args([])
    assert (a.present, a.browser) == (False, None)
    assert parser.parse_args(["--present", "--show"]).browser is True
    assert parser.parse_args(["--no-browser"]).browser is False
    with pytest.raises(SystemExit):
        parser.parse_args(["--show", "--no-browser"])


# -- the session ------------------------------------------------------------------------------


def test_presentation_mode_restyles_every_chart_of_a_session(server) -> None:
    """Setting present=True thickens the charts' series and widens their axes' type."""
    from robolab.app.session import Session

    s = Session(server, name="t-present")
    try:
        assert s.wait_settled(60)
        p = s.panels
        assert p.step.series[2]["width"] == plots.NORMAL.line
        assert p.step.axes[1]["size"] == plots.uplot_y_size(
            *plots.data_range(s.last_frame.step.data[1:], plots.series_auto(plots.STEP_SERIES)),
            plots.NORMAL,
        )
        s.apply({"present": True})
        assert s.wait_settled(60)
        assert p.step.series[2]["width"] == plots.PRESENT.line
        assert p.voltage.series[2]["width"] == plots.PRESENT.line
        assert p.step.axes[1]["font"] == plots.PRESENT.axis_font
        assert p.locus.figure["layout"]["font"]["size"] == plots.PRESENT.font_px
        assert p.inputs["present"].value is True
        assert s.internal_errors == []
    finally:
        s.close()


def test_a_rebuilt_arm_chart_keeps_its_axis_and_style(server) -> None:
    """Switching planar_2r to Cartesian control rebuilds the chart with the sized y axis."""
    from robolab.app.arm_plan import robot_by_name
    from robolab.app.session import Session

    s = Session(server, robot=robot_by_name("planar_2r"), name="t-arm")
    try:
        assert s.wait_settled(120)
        s.apply({"present": True})
        assert s.wait_settled(120)
        s.apply({"arm_controller": "cartesian"})
        assert s.wait_settled(120)
        ap = s.pane("arm").widgets
        chart = ap.chart
        assert [x["label"] for x in chart.series[1:]] == list(ap.chart_labels)
        assert chart.axes == chart_axes(plots.PRESENT)
        assert chart.series[1]["width"] == plots.PRESENT.line - 0.5
        assert chart.padding == plots.chart_padding(plots.PRESENT)
        assert s.internal_errors == []
    finally:
        s.close()
