"""Visual regression: the studio in Chromium against committed baselines (Pillow).

Each case opens a fresh studio at 1280x800, device scale factor 1, with the studio's fixed
initial camera and no animation playing, waits for the readiness signal and takes a PNG
with the volatile regions masked (the status line with its frame counter, notifications).
A pixel differs when its largest channel difference exceeds PIXEL_THRESHOLD; the picture
fails when more than BUDGET of the pixels differ.

Refresh the baselines after an intended change of the studio's look:

    ROBOLAB_UPDATE_BASELINES=1 bash scripts/test.sh -m browser -k visual

On failure, actual.png, expected.png, diff.png (differing pixels in red, masks in blue)
and page.html are written to $ROBOLAB_ARTIFACTS/browser/<test>/ (default test-artifacts/).
"""

from __future__ import annotations

import io
import os
from pathlib import Path
from typing import Any

import pytest
from PIL import Image, ImageDraw

from robolab.app.format import STATUS_ID
from robolab.tools import browser as br

BASELINES = Path(__file__).resolve().parent / "baselines"
"""Committed baseline pictures, one PNG per case."""

PIXEL_THRESHOLD = 16
"""Largest channel difference [0-255] still counted as the same pixel (anti-aliasing)."""

BUDGET = 0.02
"""Largest share of differing pixels a picture may have (2 %)."""

MASK_COLOR = "#ff00ff"
"""Colour painted over masked regions, in the baselines and the actual pictures alike."""

CASES: dict[str, dict[str, Any]] = {
    "studio_single_link_pd": {"robot": None, "settings": {}},
    "studio_planar_2r_pid": {"robot": "planar_2r", "settings": {"controller": "PID"}},
}
"""Baseline name -> studio robot and Session.apply settings."""


def updating() -> bool:
    """Whether this run rewrites the baselines (ROBOLAB_UPDATE_BASELINES=1)."""
    return os.environ.get("ROBOLAB_UPDATE_BASELINES", "") not in ("", "0")


def masked_screenshot(page: Any) -> Image.Image:
    """The viewport as shown, with the volatile regions painted over."""
    # Notifications still shown (the software-rendering toast is hidden by new_page).
    toasts = page.locator(".mantine-Notification-root:not([data-robolab-hidden])")
    masks = [page.locator(f"#{STATUS_ID}"), toasts]
    png = page.screenshot(
        animations="disabled", caret="hide", mask=masks, mask_color=MASK_COLOR, scale="css"
    )
    return Image.open(io.BytesIO(png)).convert("RGB")


def save_failure(d: Path, page: Any, actual: Image.Image, expected: Any, diff: Any) -> Path:
    """Write actual, expected and diff pictures and the page HTML to ``d``; return it."""
    actual.save(d / "actual.png")
    if expected is not None:
        expected.save(d / "expected.png")
    if diff is not None:
        diff.save(d / "diff.png")
    (d / "page.html").write_text(page.content(), encoding="utf-8")
    return d


def check_against_baseline(failure_dir: Any, page: Any, name: str) -> br.ImageDiff | None:
    """Compare the page with baseline ``name`` (or rewrite it when updating)."""
    actual = masked_screenshot(page)
    path = BASELINES / f"{name}.png"
    if updating():
        BASELINES.mkdir(parents=True, exist_ok=True)
        actual.save(path, optimize=True)
        print(f"\nvisual {name}: baseline written to {path}")
        return None
    if not path.is_file():
        d = save_failure(failure_dir(), page, actual, None, None)
        pytest.fail(
            f"no baseline {path}; create it with ROBOLAB_UPDATE_BASELINES=1 bash "
            f"scripts/test.sh -m browser -k visual (actual picture in {d})"
        )
    expected = Image.open(path).convert("RGB")
    diff = br.compare_images(actual, expected, pixel_threshold=PIXEL_THRESHOLD)
    print(
        f"\nvisual {name}: {diff.differing} of {diff.compared} pixels differ "
        f"({100 * diff.fraction:.3f} %), largest channel difference {diff.max_delta}"
    )
    if not diff.size_matches or diff.fraction > BUDGET:
        d = save_failure(failure_dir(), page, actual, expected, diff.diff_image)
        pytest.fail(
            f"{name}: {100 * diff.fraction:.2f} % of pixels differ from {path} (budget "
            f"{100 * BUDGET:g} %, sizes {actual.size} vs {expected.size}); see {d}. If the "
            "change is intended: ROBOLAB_UPDATE_BASELINES=1 bash scripts/test.sh -m browser "
            "-k visual"
        )
    return diff


@pytest.mark.browser
@pytest.mark.parametrize("name", sorted(CASES))
def test_studio_matches_baseline(
    failure_dir: Any, make_studio: Any, ready_page: Any, name: str
) -> None:
    """The studio's picture differs from its committed baseline in at most 2 % of pixels."""
    case = CASES[name]
    page, session = ready_page(make_studio(case["robot"]), settings=case["settings"])
    check_against_baseline(failure_dir, page, name)
    assert session.internal_errors == []


@pytest.mark.browser
def test_a_changed_design_exceeds_the_budget(make_studio: Any, ready_page: Any) -> None:
    """Moving the overshoot spec from 5 % to 20 % changes more than 2 % of the picture."""
    if updating():
        pytest.skip("baselines are being rewritten")
    page, session = ready_page(make_studio(None), settings={"overshoot_pct": 20.0})
    assert session.values()["overshoot_pct"] == 20.0
    expected = Image.open(BASELINES / "studio_single_link_pd.png").convert("RGB")
    diff = br.compare_images(masked_screenshot(page), expected, pixel_threshold=PIXEL_THRESHOLD)
    print(f"\nvisual changed design: {100 * diff.fraction:.3f} % of pixels differ")
    assert diff.size_matches
    assert diff.fraction > BUDGET


def _picture(size: tuple[int, int], rects: list[tuple[int, int, int, int, str]]) -> Image.Image:
    img = Image.new("RGB", size, "white")
    draw = ImageDraw.Draw(img)
    for x, y, w, h, colour in rects:
        draw.rectangle((x, y, x + w - 1, y + h - 1), fill=colour)
    return img


def test_compare_images_counts_pixels_beyond_the_threshold() -> None:
    """A 10x10 block changed by more than the threshold is 100 differing pixels."""
    a = _picture((100, 50), [(10, 10, 10, 10, "#000000")])
    b = _picture((100, 50), [])
    d = br.compare_images(a, b, pixel_threshold=16)
    assert (d.differing, d.compared, d.max_delta) == (100, 5000, 255)
    assert d.fraction == pytest.approx(100 / 5000)


def test_compare_images_ignores_small_deltas_and_masks() -> None:
    """Changes up to the threshold and changes inside a mask do not count."""
    a = _picture((100, 50), [(0, 0, 100, 50, "#f0f0f0"), (60, 20, 5, 5, "#000000")])
    b = _picture((100, 50), [])  # white: every pixel of a is 15 darker, except the block
    d = br.compare_images(a, b, pixel_threshold=16, masks=[(60, 20, 5, 5)])
    assert (d.differing, d.compared, d.max_delta) == (0, 5000 - 25, 15)
    assert d.diff_image.getpixel((62, 22)) == (80, 120, 255)  # masks drawn in blue


def test_compare_images_rejects_a_size_change() -> None:
    """Pictures of different sizes never pass (fraction 1)."""
    d = br.compare_images(_picture((100, 50), []), _picture((100, 51), []))
    assert not d.size_matches
    assert d.fraction == 1.0
