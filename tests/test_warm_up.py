"""The kernels' warm-up tells the operator when it is compiling and how far along, and says
nothing on a warm start."""

from __future__ import annotations

import logging
import time

from daisy_runtime.runtime import warm_up as w


def _messages(caplog):
    return [r.getMessage() for r in caplog.records if r.name == w.__name__]


def test_a_slow_warm_up_says_it_compiles_and_each_slow_part_s_progress(caplog, monkeypatch):
    monkeypatch.setattr(w, "SLOW_S", 0.05)
    caplog.set_level(logging.INFO, logger=w.__name__)
    w.warm_up([("the gait", lambda: time.sleep(0.2)), ("the map", lambda: None)])
    said = _messages(caplog)
    assert said[0].startswith("compiling kernels (")
    assert "the first run after an install or an edit" in said[0]
    assert any(m.startswith("compiling kernels: the gait ready, ") and " of " in m for m in said)
    assert not any("the map ready" in m for m in said)  # a quick part is not announced
    assert "compiled kernels ready in" in said[-1]


def test_a_warm_start_says_nothing_at_info(caplog):
    caplog.set_level(logging.INFO, logger=w.__name__)
    sigs = w.warm_up([("the gait", lambda: None)])
    assert _messages(caplog) == []
    assert isinstance(sigs, dict) and sigs  # every kernel's signatures, loaded or not
