"""tools/plot_footholds.py: a Fig. 2 / Fig. 7 style PNG from a short adaptive run.

11 s: stand-up (3 s) and the third swing half done (a swing lasts pi / omega_0, about 3 s), so
the legs in swing have a predicted and a corrected foothold apart.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

pytest.importorskip("matplotlib")

REPO = Path(__file__).resolve().parent.parent


def _tool():
    sys.path.insert(0, str(REPO / "tools"))
    try:
        import plot_footholds
    finally:
        sys.path.pop(0)
    return plot_footholds


@pytest.mark.timeout(60)
def test_plot_footholds_writes_a_png_with_footholds(tmp_path, capsys):
    out = tmp_path / "footholds.png"
    argv = ["--config", str(REPO / "configs" / "obstacles.yaml"), "--seed", "1", "--time", "11"]
    argv += ["--controller", "adaptive", "--out", str(out)]
    assert _tool().main(argv) == 0
    data = out.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(data) > 20_000, f"PNG of {len(data)} bytes: too small for three panels"
    printed = capsys.readouterr().out
    drawn = re.search(r"drew (\d+) footholds", printed)
    assert drawn is not None, printed
    assert int(drawn.group(1)) >= 1, printed
    assert f"wrote {out}" in printed


def test_plot_footholds_rejects_a_bad_config(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    robot = REPO / "configs" / "daisy.yaml"
    bad.write_text(f"robot: {robot}\nscenario: {{name: x}}\nrates: {{base_rate_hz: -5}}\n")
    assert _tool().main(["--config", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "configuration rejected" in err and "rates.base_rate_hz" in err, err
    assert not (tmp_path / "x.png").exists()


def test_plot_footholds_names_the_plot_extra_without_matplotlib(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)  # import matplotlib -> ImportError
    assert _tool().main(["--out", str(tmp_path / "x.png")]) == 2
    assert "[plot]" in capsys.readouterr().err
