"""``robolab loadtest``: a real run against a subprocess studio, and its parts on known data."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import os
import subprocess
import sys
import types
from collections.abc import Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import msgspec
import numpy as np
import pytest
import zstandard

from robolab.app.workers import default_workers
from robolab.tools import loadtest
from robolab.tools.editlog import EditLog
from robolab.tools.loadtest import Figures, check_budgets, log_errors
from robolab.tools.probes import (
    PagePlant,
    figure_traces,
    nearest,
    overshoot_from_poles,
    set_distance,
    trace_xy,
)
from robolab.tools.procstat import CpuTimes, cpu_times, sample_tree, steal_share
from robolab.tools.wsclient import View, decode_frame


def parse(*argv: str) -> argparse.Namespace:
    """The options of ``robolab loadtest ARGV``."""
    p = argparse.ArgumentParser()
    loadtest.add_arguments(p)
    return p.parse_args(list(argv))


def run_loadtest(tmp: Path, *argv: str) -> tuple[int, dict[str, Any], str]:
    """(exit status, the --json document, what it printed) of one in-process run."""
    out = tmp / "figures.json"
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        rc = loadtest.run(parse(*argv, "--json", str(out)))
    doc = json.loads(out.read_text()) if out.exists() else {}
    return rc, doc, buf.getvalue()


@pytest.fixture(scope="module")
def overshoot_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict[str, Any], str]:
    """2 students drag the overshoot slider for 3 s against a studio the tool started."""
    tmp = tmp_path_factory.mktemp("loadtest")
    return run_loadtest(tmp, "--clients", "2", "--seconds", "3", "--log", str(tmp / "serve.log"))


def test_every_student_got_answers(overshoot_run: tuple[int, dict[str, Any], str]) -> None:
    """Both students connected, saw a first plot, and every edit they sent was answered."""
    rc, doc, _ = overshoot_run
    fig = doc["figures"]
    assert rc == 0
    assert fig["connected"] == 2 and fig["errors"] == []
    assert len(fig["per_student"]) == 2
    for s in fig["per_student"]:
        assert s["edits_sent"] == 60  # 3 s at 20 edits/s
        assert s["edits_answered"] == 60 and s["never_answered"] == 0
        assert s["shown_exactly"] > 0 and s["unmatched"] == 0 and s["decode_errors"] == 0
        assert s["first_plot_s"] is not None and s["first_plot_s"] > 0


def test_latencies_are_positive_finite_and_ordered(
    overshoot_run: tuple[int, dict[str, Any], str],
) -> None:
    """p50 <= p95 <= p99 <= max, all positive and finite; updates per second are measured."""
    fig = overshoot_run[1]["figures"]
    qs = [fig[k] for k in ("latency_p50_ms", "latency_p95_ms", "latency_p99_ms", "latency_max_ms")]
    assert all(math.isfinite(q) and q > 0 for q in qs)
    assert qs == sorted(qs)
    assert 0 < fig["updates_per_s_min"] <= fig["updates_per_s_median"] <= 20.0 + 1e-9


def test_each_students_last_plot_shows_its_last_value(
    overshoot_run: tuple[int, dict[str, Any], str],
) -> None:
    """The coalescing guarantee holds for both students (decoded from the plot data)."""
    fig = overshoot_run[1]["figures"]
    assert fig["last_value_failed"] == []
    assert [s["last_ok"] for s in fig["per_student"]] == [True, True]


def test_the_server_is_measured_and_its_log_is_clean(
    overshoot_run: tuple[int, dict[str, Any], str],
) -> None:
    """CPU, memory and pushes of the studio process are measured; it stopped cleanly."""
    doc = overshoot_run[1]
    fig = doc["figures"]
    assert isinstance(fig["server_pid"], int)
    assert fig["server_cpu_cores"] > 0 and fig["server_cpu_ms_per_push"] > 0
    for k in ("rss_idle_mb", "rss_start_mb", "rss_connected_mb", "rss_after_mb"):
        assert fig[k] > 10  # a Python process with viser loaded
    assert fig["pushes"] > 0 and fig["bytes_per_push_median"] > 0
    assert fig["server_errors"] == [] and fig["server_exit_code"] == 0
    assert doc["server_command"][-4:-2] == ["--host", "127.0.0.1"]
    assert "--workers" not in doc["server_command"]


def test_the_memory_start_follows_a_warm_up_in_every_studio_process(
    overshoot_run: tuple[int, dict[str, Any], str],
) -> None:
    """Warm-up students visit each studio process before the memory start is taken."""
    fig = overshoot_run[1]["figures"]
    processes = len(fig["split"])  # one count per listening process, students or not
    assert processes == default_workers()
    assert fig["warmed"] == [processes, processes]
    assert f"after warming {processes} of {processes} studio processes" in overshoot_run[2]


def test_the_json_has_every_field(overshoot_run: tuple[int, dict[str, Any], str]) -> None:
    """The --json document holds every figure of Figures and one verdict per budget."""
    doc = overshoot_run[1]
    assert set(doc["figures"]) == set(Figures.__dataclass_fields__)
    assert [v["key"] for v in doc["budgets"]] == [b.key for b in loadtest.BUDGETS]
    assert doc["figures"]["loadavg_start"] and doc["figures"]["loadavg_end"]


def test_the_table_is_printed(overshoot_run: tuple[int, dict[str, Any], str]) -> None:
    """The readable report names the run, the latency line, the load average and budgets."""
    text = overshoot_run[2]
    assert text.startswith("robolab loadtest: 2 students (50 ms apart) at http://127.0.0.1:")
    assert "  each: spec slider 'Overshoot M_p [%]', 20 edits/s each for 3 s\n" in text
    assert "latency edit -> plot showing it" in text
    assert "load average at start: " in text and "\nbudgets:\n" in text


def test_the_machine_baseline_is_measured_in_the_same_run(
    overshoot_run: tuple[int, dict[str, Any], str],
) -> None:
    """One frame alone is measured before the class, back to back and at one student's pace
    (1/rate apart); CPU per frame is printed as its ratio to the first."""
    _, doc, text = overshoot_run
    fig = doc["figures"]
    ref, paced = fig["reference_frame_ms"], fig["reference_paced_ms"]
    assert math.isfinite(ref) and ref > 0
    assert math.isfinite(paced) and paced > 0
    assert doc["cpu_per_push_over_reference"] == pytest.approx(fig["server_cpu_ms_per_push"] / ref)
    ratio = doc["cpu_per_push_over_reference"]
    over_paced = fig["server_cpu_ms_per_push"] / paced
    assert (
        f" per pushed frame = {ratio:.2f}x one frame alone ({over_paced:.2f}x one at a "
        "student's pace)\n" in text
    )
    assert (
        f"one overshoot frame alone {ref:.2f} ms CPU back to back, {paced:.2f} ms one every "
        "50 ms (one student's pace) (measured before the class" in text
    )


def test_the_server_cpu_is_split_by_thread(overshoot_run: tuple[int, dict[str, Any], str]) -> None:
    """The compute threads and viser's event loop are named; "other" is the rest of the CPU
    per pushed frame (none when the threads' rounded counters reach it)."""
    _, doc, text = overshoot_run
    fig = doc["figures"]
    split = dict(fig["server_cpu_ms_per_push_by_thread"])
    assert {"compute", "event loop", "other"} <= set(split)
    assert split["compute"] > 0 and split["event loop"] > 0
    named = sum(v for k, v in split.items() if k != "other")
    assert split["other"] == pytest.approx(max(fig["server_cpu_ms_per_push"] - named, 0.0))
    line = ", ".join(f"{k} {v:.2f}" for k, v in fig["server_cpu_ms_per_push_by_thread"])
    assert f"  server CPU by thread             {line} ms per pushed frame\n" in text


def test_the_run_reports_the_cpu_the_hypervisor_took(
    overshoot_run: tuple[int, dict[str, Any], str],
) -> None:
    """The window's steal share of the machine's CPU time is a figure and a report line."""
    _, doc, text = overshoot_run
    steal = doc["figures"]["steal_pct"]
    assert 0.0 <= steal <= 100.0
    assert f"CPU stolen by the hypervisor     {steal:.1f} % of this machine's CPU time" in text
    warned = "warning: the hypervisor gave" in text
    assert warned == (steal > loadtest.STEAL_WARN_PCT)


def test_a_gain_edit_is_read_back_from_the_closed_loop_poles(tmp_path: Path) -> None:
    """Kp: the gains switch to manual, and every typed gain decodes from the poles drawn."""
    rc, doc, _ = run_loadtest(
        tmp_path, "--clients", "1", "--seconds", "2", "--input", "Kp", "--no-warmup",
        "--no-reference",
    )  # fmt: skip
    fig = doc["figures"]
    assert rc == 0 and fig["errors"] == []
    s = fig["per_student"][0]
    assert s["edits_sent"] == 40 and s["never_answered"] == 0 and s["unmatched"] == 0
    assert s["shown_exactly"] > 0 and s["last_ok"] is True


# -- parts on known data -------------------------------------------------------------------


def test_editlog_answers_overtaken_stale_and_repeats() -> None:
    """A frame answers its edit and every older one; older and equal frames do not count."""
    log = EditLog()
    log.send(1.0, 5)
    log.send(2.0, 6)
    log.send(3.0, 7)
    assert log.observe(2.5, 6).kind == "answer"  # answers edits 0 and 1 at once
    assert log.latencies == [1.5, 0.5]
    assert log.observe(2.6, 6).kind == "repeat"
    assert log.observe(2.7, 5).kind == "stale"
    assert log.observe(2.8, 9).kind == "unmatched"
    assert log.never_answered == 1 and not log.last_ok
    out = log.observe(3.25, 7)
    assert (out.kind, out.edit, out.answered) == ("answer", 2, 1)
    assert log.latencies == [1.5, 0.5, 0.25]
    assert (log.shown_exactly, log.stale, log.repeats, log.unmatched) == (2, 1, 1, 1)
    assert log.never_answered == 0 and log.last_ok


def test_editlog_matches_a_repeated_value_to_its_latest_send() -> None:
    """A value sent twice (a sweep that came round) answers the newer send."""
    log = EditLog()
    log.send(1.0, 3)
    log.send(2.0, 4)
    log.send(3.0, 3)
    assert log.observe(3.5, 3).edit == 2
    assert log.latencies == [2.5, 1.5, 0.5]


def test_the_starting_value_is_not_an_answer() -> None:
    """A frame showing the page's starting value (candidate 0) after edits is stale."""
    log = EditLog()
    log.last_shown = -1
    assert log.observe(0.5, 0).kind == "repeat"
    log.send(1.0, 2)
    assert log.observe(1.5, 2).kind == "answer"
    assert log.observe(1.6, 0).kind == "stale"
    assert not log.last_ok


def _frame(messages: list[dict[str, Any]], arrays: list[np.ndarray]) -> bytes:
    """A server -> client frame laid out as viser's _message_producer does."""
    inner = msgspec.msgpack.encode(
        {"messages": messages, "binaryBufferLengths": [a.nbytes for a in arrays]}
    )
    comp = zstandard.ZstdCompressor(level=1).compress(inner)
    out = bytearray(len(inner).to_bytes(8, "little") + len(comp).to_bytes(8, "little") + comp)
    for a in arrays:
        out += b"\0" * ((8 - len(out) % 8) % 8)
        out += a.tobytes()
    return bytes(out)


def test_decode_frame_resolves_binary_placeholders() -> None:
    """Arrays after the msgpack part come back with their dtype, whatever the padding and
    however deep in lists; lists of numbers as they are; a script message keeps only its type."""
    a = np.arange(5, dtype="<f8")
    b = np.array([1.5, 2.5, 3.5], dtype="<f4")
    msgs: list[dict[str, Any]] = [
        {
            "type": "GuiUpdateMessage",
            "uuid": "u",
            "updates": {
                "data": [
                    {"__binary_index": 0, "dtype": "<f8"},
                    [0.5, 0.5, 0.5],
                    {"__binary_index": 1, "dtype": "<f4"},
                    [1.0, [2.0, {"__binary_index": 0, "dtype": "<f8"}]],
                ]
            },
        },
        {"type": "RunJavascriptMessage", "source": "x" * 100_000},
        {"type": "GuiUpdateMessage", "uuid": "v", "updates": {"content": "[1, 2]", "n": [1]}},
    ]
    out = decode_frame(_frame(msgs, [a, b]))
    assert out[1] == {"type": "RunJavascriptMessage"}
    assert out[2] == msgs[2]
    data = out[0]["updates"]["data"]
    assert data[0].dtype == np.dtype("<f8") and data[0].tolist() == a.tolist()
    assert data[1] == [0.5, 0.5, 0.5]
    assert data[2].dtype == np.dtype("<f4") and data[2].tolist() == b.tolist()
    assert data[3][0] == 1.0 and data[3][1][0] == 2.0 and data[3][1][1].tolist() == a.tolist()
    with pytest.raises(ValueError, match="a viser frame has a 16-byte header"):
        decode_frame(b"\0" * 8)


def test_view_tracks_widgets_plots_and_poses() -> None:
    """Creation, updates, removal, plot props and scene poses are applied as the page does."""
    v = View()
    ch = v.apply(
        [
            {
                "type": "GuiSliderMessage",
                "uuid": "s",
                "container_uuid": "root",
                "value": 5.0,
                "props": {"label": "Overshoot M_p [%]", "min": 0.0},
            },
            {
                "type": "GuiPlotlyMessage",
                "uuid": "p",
                "container_uuid": "root",
                "props": {"_plotly_json_str": ""},
            },
            {"type": "SetPositionMessage", "name": "/robot/j1", "position": [1, 2, 3]},
        ]
    )
    assert ch.plot_uuids == set() and ch.poses("/robot") == 1
    ch = v.apply(
        [
            {"type": "GuiUpdateMessage", "uuid": "s", "updates": {"value": 7.5, "disabled": True}},
            {"type": "GuiUpdateMessage", "uuid": "p", "updates": {"_plotly_json_str": "{}"}},
        ]
    )
    assert ch.plot_uuids == {"p"} and ch.gui["s"] == {"value", "disabled"}
    w = v.find("Overshoot M_p [%]", ("GuiSliderMessage",))
    assert w is not None and w.value == 7.5 and w.props["disabled"] is True
    assert v.nodes["/robot/j1"]["position"] == (1.0, 2.0, 3.0)
    v.apply([{"type": "GuiRemoveMessage", "uuid": "s"}])
    assert v.find("Overshoot M_p [%]") is None


def _pair(mp_pct: float, wn: float) -> np.ndarray:
    z = -math.log(mp_pct / 100) / math.sqrt(math.pi**2 + math.log(mp_pct / 100) ** 2)
    p = complex(-z * wn, wn * math.sqrt(1 - z * z))
    return np.array([p, p.conjugate()])


def _round4(x: np.ndarray) -> np.ndarray:
    return np.array([complex(float(f"{c.real:.4g}"), float(f"{c.imag:.4g}")) for c in x])


def test_overshoot_decodes_from_desired_poles_rounded_to_4_digits() -> None:
    """M_p of the desired pair, rounded to 4 significant digits, still picks the value sent."""
    cands = np.round(np.arange(2.0, 32.0, 0.1), 1)
    for mp in (2.0, 5.0, 13.7, 31.9):
        shown = overshoot_from_poles(_round4(_pair(mp, 5.8)))
        assert shown is not None
        assert cands[nearest(np.abs(cands - shown), 0.04)] == mp
    assert overshoot_from_poles(np.array([-3.0 + 0j])) is None


def _xy_equal(a: Any, b: Any) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return all(np.array_equal(p, q, equal_nan=True) for p, q in zip(a, b, strict=True))


def test_trace_xy_reads_a_trace_as_figure_traces_does() -> None:
    """The one-trace reader gives every trace of studio loci exactly as the full decode does,
    and None for a name the figure lacks."""
    from robolab.app.model import DEFAULTS, compute_single

    for controller in ("P", "PD", "PID"):
        for mp in (2.0, 9.5, 30.0):
            frame = compute_single(dict(DEFAULTS, controller=controller, overshoot_pct=mp))
            assert frame.locus is not None
            js = frame.locus.to_json()
            full = figure_traces(js)
            assert "desired poles" in full
            for name in [*full, "no such trace"]:
                assert _xy_equal(trace_xy(js, name), full.get(name)), name


@pytest.mark.parametrize(
    "data",
    [
        [{"name": "a", "x": [1, 2.5, None], "y": [0, -1, 3]}],  # ints, a gap
        [{"x": [9], "y": [9]}, {"name": "a", "x": None, "y": []}],  # no name; null x
        [{"name": "a", "x": [1, 2], "y": [1]}, {"name": "a", "x": [3], "y": [4]}],  # skipped
        [{"name": "a", "x": ["1"], "y": [2]}, {"name": "a", "x": [5], "y": [6]}],  # text
        [7, {"name": "a", "x": [1], "y": [2]}],  # not a trace
        [{"name": None, "x": [1], "y": [2]}, {"name": "a", "x": [[1]], "y": [2]}],
    ],
)
def test_trace_xy_agrees_on_odd_figures(data: list[Any]) -> None:
    """Figures the fast reader does not expect give figure_traces' answer."""
    js = json.dumps({"data": data, "layout": {}})
    assert _xy_equal(trace_xy(js, "a"), figure_traces(js).get("a"))
    assert _xy_equal(trace_xy(js, "None"), figure_traces(js).get("None"))
    assert trace_xy("not json", "a") is None


def test_page_plant_poles_match_the_studio_analysis() -> None:
    """The closed-loop poles computed from the page's numbers are robolab's own (PD, PID)."""
    from robolab import Gains, Motor, analyze

    m = dict(J_m=0.0625, J_l=0.25, r=0.5, B=0.01, R=1.0, L=1e-3, K_t=0.5, K_b=0.5)
    for ctrl, kd, ki in (("PD", 0.2, 0.0), ("PID", 0.2, 3.0)):
        plant = PagePlant(m, True, ctrl, kd, ki)
        ours = np.sort_complex(plant.closed_loop_poles(4.0))
        theirs = np.sort_complex(
            np.array(analyze(Motor(**m), Gains(4.0, kd, ki, controller=ctrl)).poles)
        )
        assert np.allclose(ours, theirs, rtol=1e-9)


def test_set_distance_tells_neighbouring_gains_apart_after_rounding() -> None:
    """Poles of gains 0.5 % apart, drawn with 4 digits, decode to the gain that made them."""
    m = dict(J_m=0.0625, J_l=0.25, r=0.5, B=0.0, R=1.0, L=1e-5, K_t=0.5, K_b=0.5)
    plant = PagePlant(m, True, "PD", 0.3, 0.0)
    gains = 2.0 * 1.005 ** np.arange(40)
    table = np.array([np.sort_complex(plant.closed_loop_poles(k)) for k in gains])
    for i in (0, 17, 39):
        assert nearest(set_distance(table, _round4(table[i])), 1e-3) == i
    assert nearest(set_distance(table, table[0][:2]), 1e-3) == -1  # a pole missing


def _figures(**changes: Any) -> Figures:
    base = Figures(
        students=30,
        input="overshoot",
        input_description="",
        rate=20.0,
        seconds=15.0,
        burst=False,
        robot="",
        url="",
        server_pid=1,
        loadavg_start="",
        loadavg_end="",
        connected=30,
        first_plot_max_s=1.0,
        first_plot_median_s=0.5,
        edits_sent=9000,
        edits_answered=9000,
        shown_exactly=9000,
        never_answered=0,
        stale_frames=0,
        repeat_frames=0,
        unmatched_frames=0,
        decode_errors=0,
        last_value_failed=(),
        latency_p50_ms=10.0,
        latency_p95_ms=40.0,
        latency_p99_ms=45.0,
        latency_max_ms=50.0,
        updates_per_s_min=18.0,
        updates_per_s_median=19.0,
        animation_fps_min=None,
        animation_fps_median=None,
        pushes=8000,
        bytes_per_push_median=6000.0,
        bytes_per_push_p95=7000.0,
        bytes_per_s_total=1e6,
        server_cpu_cores=0.5,
        server_cpu_ms_per_push=0.8,
        rss_idle_mb=150.0,
        rss_start_mb=200.0,
        warmed=(2, 2),
        rss_connected_mb=260.0,
        rss_after_mb=210.0,
        rss_per_student_mb=2.0,
        rss_after_over_start_pct=5.0,
        server_log="x",
        server_errors=(),
        server_exit_code=0,
        client_cpu_share=0.2,
        client_lag_connect_max_ms=5.0,
        client_lag_window_p99_ms=1.0,
        send_lag_p95_ms=1.0,
        backends={},
        errors=(),
    )
    return replace(base, **changes)


def _missed(fig: Figures) -> list[str]:
    return [v.message for v in check_budgets(fig) if v.applies and not v.ok]


def test_check_passes_a_run_within_every_budget() -> None:
    """The synthetic run above meets every budget that covers it."""
    assert _missed(_figures()) == []


def test_check_names_each_missed_budget() -> None:
    """Every figure past its budget gives one line naming figure, bound and scope."""
    fig = _figures(
        latency_p95_ms=751.0,
        updates_per_s_min=3.5,
        bytes_per_push_median=100_000.0,
        server_cpu_ms_per_push=6.0,
        rss_per_student_mb=11.5,
        rss_after_over_start_pct=12.5,
        never_answered=3,
        last_value_failed=(4,),
        server_errors=("Traceback",),
    )
    assert _missed(fig) == [
        "p95 latency: 751 ms > 50 ms (up to 30 students at up to 20 edits/s)",
        "plot updates/s of the slowest student: 3.5/s < 15/s (up to 30 students at 20 edits/s)",
        "median bytes per push: 100 KB > 8 KB (spec, gain or motor edits)",
        "server CPU per pushed frame: 6 ms > 1 ms (whenever the server's CPU is measured)",
        "server memory per student: 11.5 MB > 3 MB (whenever the server's memory is measured)",
        "server memory after everyone left, above the start: 12.5% > 10% "
        "(whenever the server's memory is measured)",
        "edits never answered: 3 > 0 (runs with edits)",
        "students whose last plot does not show their last value: 1 > 0 (runs with edits)",
        "error lines in the server log: 1 > 0 (whenever the server's log is read)",
    ]


def test_check_chooses_the_budgets_of_the_class_size_and_mode() -> None:
    """60 students get the 100 ms row, --burst the first-plot row, arm_play the fps row."""
    assert _missed(_figures(students=60, connected=60, latency_p95_ms=120.0)) == [
        "p95 latency: 120 ms > 100 ms (31 to 60 students at up to 20 edits/s)"
    ]
    assert (
        _missed(_figures(students=60, connected=60, latency_p95_ms=90.0, updates_per_s_min=3.0))
        == []
    )
    assert _missed(_figures(burst=True, first_plot_max_s=7.25)) == [
        "time until every student sees a first plot: 7.25 s > 5 s (--burst with up to 30 students)"
    ]
    assert _missed(_figures(burst=True, first_plot_max_s=None)) == [
        "time until every student sees a first plot: not measured, budget ≤ 5 s (--burst "
        "with up to 30 students)"
    ]
    arm = _figures(
        input="arm_play",
        rate=0.0,
        latency_p95_ms=None,
        updates_per_s_min=None,
        animation_fps_min=21.0,
        bytes_per_push_median=20_000.0,
    )
    assert _missed(arm) == [
        "animation frames/s of the slowest arm: 21/s < 25/s (arm_play with up to 30 students)"
    ]
    attached = _figures(
        server_pid=None,
        server_cpu_ms_per_push=None,
        rss_per_student_mb=None,
        rss_after_over_start_pct=None,
        server_errors=None,
    )
    assert _missed(attached) == []


def test_check_exit_status(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """--check exits 1 and lists the misses when a budget is missed; without it, 0."""
    fig = _figures(latency_p95_ms=80.0)
    monkeypatch.setattr(loadtest, "_execute", lambda args: (fig, None))
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        assert loadtest.run(parse("--check")) == 1
        assert loadtest.run(parse()) == 0
    assert err.getvalue() == (
        "robolab loadtest --check: 1 budget(s) missed\n"
        "  p95 latency: 80 ms > 50 ms (up to 30 students at up to 20 edits/s)\n"
    )


def test_options_that_cannot_work_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    """Wrong combinations exit 2 with a message naming the option."""
    assert loadtest.run(parse("--server-pid", "1")) == 2
    assert loadtest.run(parse("--clients", "0")) == 2
    assert loadtest.run(parse("--url", "http://127.0.0.1:1/", "--workers", "2")) == 2
    assert capsys.readouterr().err.splitlines() == [
        "robolab loadtest: --server-pid needs --url (the started studio is measured anyway)",
        "robolab loadtest: --clients must be at least 1 (got 0)",
        "robolab loadtest: --robot and --workers apply to the studio started here, not to --url",
    ]


def test_soak_missing_and_present(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """--soak: a clear message and status 2 without robolab.tools.soak, else its run() with
    the options that follow --soak, parsed by the soak's own add_arguments."""
    monkeypatch.setitem(sys.modules, "robolab.tools.soak", None)
    assert loadtest.run(parse("--soak")) == 2
    assert capsys.readouterr().err == (
        "robolab loadtest --soak: the soak test (robolab.tools.soak) is not installed in this "
        "version of robolab\n"
    )
    seen: list[argparse.Namespace] = []
    fake = types.ModuleType("robolab.tools.soak")
    fake.add_arguments = lambda p: p.add_argument("--churns", type=int, default=1000)  # type: ignore[attr-defined]

    def fake_run(args: argparse.Namespace) -> int:
        seen.append(args)
        return 7

    fake.run = fake_run  # type: ignore[attr-defined]
    monkeypatch.setitem(sys.modules, "robolab.tools.soak", fake)
    assert loadtest.run(parse("--clients", "3", "--soak", "--churns", "5")) == 7
    assert loadtest.run(parse("--soak")) == 7
    assert [vars(a) for a in seen] == [{"churns": 5}, {"churns": 1000}]


def test_log_errors_finds_the_error_lines(tmp_path: Path) -> None:
    """Traceback, ERROR, internal error and Task exception lines are errors; others not."""
    log = tmp_path / "serve.log"
    log.write_text(
        "robolab studio is running.\nTraceback (most recent call last):\n  File x\n"
        "ERROR:robolab.app:boom\nrobolab client-1: internal error in compute: x\n"
        "Task exception was never retrieved\nPress Ctrl-C to stop.\n"
    )
    assert log_errors(log) == [
        "Traceback (most recent call last):",
        "ERROR:robolab.app:boom",
        "robolab client-1: internal error in compute: x",
        "Task exception was never retrieved",
    ]
    assert log_errors(tmp_path / "missing.log") == []


@pytest.fixture
def child() -> Iterator[subprocess.Popen[bytes]]:
    """A child process holding 50 MB."""
    script = (
        "import time\n"
        "b = bytearray(50_000_000)\n"
        "b[::4096] = b'x' * len(b[::4096])  # touch every page: resident\n"
        "print(1, flush=True)\n"
        "time.sleep(60)\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE)
    assert proc.stdout is not None and proc.stdout.readline() == b"1\n"
    try:
        yield proc
    finally:
        proc.kill()
        proc.wait()


def test_sample_tree_counts_children(child: subprocess.Popen[bytes]) -> None:
    """The tree of this process includes the child, and its 50 MB are in the RSS sum."""
    tree = sample_tree(os.getpid())
    alone = sample_tree(child.pid)
    assert tree is not None and alone is not None
    assert tree.pids[0] == os.getpid() and child.pid in tree.pids
    assert alone.pids == (child.pid,) and alone.rss_bytes > 50_000_000
    assert tree.rss_bytes > alone.rss_bytes and tree.cpu_s > 0
    assert sample_tree(2**22 + 12345) is None  # no such process


def test_cpu_times_reads_the_machines_steal() -> None:
    """The cpu line of /proc/stat gives every state's ticks and the stolen ones; the share
    stolen between two readings is their steal over their total."""
    before = cpu_times("cpu  100 5 20 800 3 0 2 10 7 0\ncpu0 50 2 10 400 1 0 1 5 3 0\n")
    after = cpu_times("intr 1 2\ncpu  160 5 30 900 3 0 2 60\n")
    assert before == CpuTimes(total=940, steal=10)
    assert after == CpuTimes(total=1160, steal=60)
    assert steal_share(before, after) == pytest.approx(50 / 220)
    assert steal_share(after, before) is None and steal_share(None, after) is None
    assert cpu_times("cpu0 1 2 3\n") is None and cpu_times("cpu  1 x 3\n") is None
    assert cpu_times("cpu  1 2 3 4\n") == CpuTimes(total=10, steal=0)  # an old kernel's line
    here = cpu_times()
    assert here is not None and here.total > 0 and 0 <= here.steal <= here.total


def test_run_coroutine_nests_inside_a_running_loop() -> None:
    """run_coroutine runs from a thread whose loop is running, where asyncio.run refuses."""
    import asyncio

    async def answer() -> int:
        await asyncio.sleep(0)
        return 42

    async def caller() -> int:
        refused = answer()
        with pytest.raises(RuntimeError, match="running event loop"):
            asyncio.run(refused)
        refused.close()  # asyncio.run refused it before awaiting it
        return loadtest.run_coroutine(answer())

    # The outer call goes through run_coroutine too: this test may itself run under a running
    # loop (the browser tests' Playwright keeps one marked running for the whole session).
    assert loadtest.run_coroutine(caller()) == 42
    assert loadtest.run_coroutine(answer()) == 42


def test_run_coroutine_hands_back_the_coroutines_error() -> None:
    """An exception raised in the nested loop's thread reaches the caller unchanged."""

    async def fail() -> None:
        raise loadtest.LoadTestError("the studio went away")

    async def caller() -> None:
        loadtest.run_coroutine(fail())

    with pytest.raises(loadtest.LoadTestError, match=r"^the studio went away$"):
        loadtest.run_coroutine(caller())
