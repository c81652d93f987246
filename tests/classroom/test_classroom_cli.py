"""``robolab class export --csv`` and the default class directory."""

from __future__ import annotations

from pathlib import Path

import pytest

from robolab.classroom.cli import default_class_dir
from robolab.classroom.store import DB_NAME, ClassStore
from robolab.cli import main

HEADER = "name,lesson,furthest_step,steps_passed,last_update"


def _class(tmp_path: Path) -> Path:
    d = tmp_path / "class"
    with ClassStore(d, clock=lambda: 1_700_000_000.0) as s:
        s.record_progress("Zoë", "pd-zero", 1, True)
    return d


def test_export_to_stdout(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The grade book goes to stdout as CSV."""
    d = _class(tmp_path)
    assert main(["class", "export", "--csv", "--class-dir", str(d)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == [HEADER, "Zoë,pd-zero,2,1,2023-11-14T22:13:20Z"]


def test_export_to_a_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """--out writes UTF-8 with a BOM (spreadsheets read accents), replacing the file."""
    d = _class(tmp_path)
    out = tmp_path / "grades.csv"
    out.write_text("old")
    assert main(["class", "export", "--csv", "--class-dir", str(d), "--out", str(out)]) == 0
    raw = out.read_bytes()
    assert raw.startswith(b"\xef\xbb\xbf")
    assert raw.decode("utf-8-sig").split("\r\n") == [
        HEADER,
        "Zoë,pd-zero,2,1,2023-11-14T22:13:20Z",
        "",
    ]
    assert capsys.readouterr().err == f"wrote 1 row(s) to {out}\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["class", "grades.csv"]


def test_export_without_a_class(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A missing class directory is an error (exit 1) and is not created."""
    d = tmp_path / "nope"
    assert main(["class", "export", "--csv", "--class-dir", str(d)]) == 1
    assert capsys.readouterr().err == (
        f"robolab class export: no class directory at {d} (no {DB_NAME}); robolab serve "
        "creates it, or pass --class-dir\n"
    )
    assert not d.exists()


def test_export_needs_a_format(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Without --csv the command says which formats exist (exit 2)."""
    assert main(["class", "export", "--class-dir", str(_class(tmp_path))]) == 2
    assert capsys.readouterr().err == "robolab class export: choose a format: --csv\n"


def test_export_into_a_missing_folder(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """An --out in a folder that does not exist fails cleanly (exit 1)."""
    d = _class(tmp_path)
    out = tmp_path / "no" / "grades.csv"
    assert main(["class", "export", "--csv", "--class-dir", str(d), "--out", str(out)]) == 1
    assert capsys.readouterr().err.startswith("robolab class export: [Errno 2] ")


def test_default_class_dir(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    """$XDG_DATA_HOME/robolab/class when set to an absolute path, else ~/.local/share/..."""
    monkeypatch.setenv("HOME", str(tmp_path))
    monkeypatch.setenv("XDG_DATA_HOME", "/srv/data")
    assert default_class_dir() == Path("/srv/data/robolab/class")
    monkeypatch.setenv("XDG_DATA_HOME", "relative/path")
    assert default_class_dir() == tmp_path / ".local/share/robolab/class"
    monkeypatch.delenv("XDG_DATA_HOME")
    assert default_class_dir() == tmp_path / ".local/share/robolab/class"
