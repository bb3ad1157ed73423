"""daisy-bench: it runs and writes every key (no timing is asserted: figures are machine-bound)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from daisy_runtime.apps import benchmarks
from daisy_runtime.apps.bench import main
from daisy_runtime.planning.potential_field import FieldSpec, brute_force_potential


def test_quick_bench_writes_every_figure(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert main(["--quick", "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    for key, (stat, _target, _kind) in benchmarks.TARGETS.items():
        assert key in figures, key
        value = figures[key][stat]
        assert isinstance(value, float) and math.isfinite(value) and value > 0, (key, value)
        if "p99" in figures[key]:
            assert figures[key]["p50"] <= figures[key]["p99"] <= figures[key]["max"]
    for key in (
        "field_build_reference_ms",
        "handover_us",
        "cpg_tick_in_run_us",
        "cpg_tick_paced_us",
    ):
        assert figures[key]["n"] > 0
    tick = figures["cpg_tick_us"]  # replayed ticks: warm-up pass dropped, every tick timed
    assert tick["passes"] >= 1 and tick["n"] == tick["passes"] * tick["ticks_per_pass"]
    sched = figures["scheduler_lateness_ms"]
    assert sched["ticks"] >= 400 and isinstance(sched["sched_fifo"], bool)
    assert figures["map_update_ms"]["points"] > 50_000  # a full-resolution frame
    printed = capsys.readouterr().out
    for key in benchmarks.TARGETS:
        assert key in printed  # each figure printed beside its target
    assert "SCHED_FIFO" in printed


def test_the_reference_is_eq7_built_the_paper_s_way():
    """The paper-style reference computes the same field (its gradient by finite differences)."""
    h = benchmarks.field_test_map(n=30, dangerous=40, seed=2)
    spec = FieldSpec(kind="height", threshold=0.03, eta_m2=0.02)
    p, dx, dy = benchmarks.paper_reference_field(h, 0.05, spec, 0.0)
    exact = brute_force_potential(h, (0.0, 0.0), 0.05, spec, 0.0, gradient=True)
    np.testing.assert_allclose(p, exact[0], rtol=1e-9, atol=1e-9 * exact[0].max())
    assert np.corrcoef(dx.ravel(), exact[1].ravel())[0, 1] > 0.9  # central differences


@pytest.mark.parametrize(
    ("key", "figures", "met"),
    [
        ("cpg_tick_us", {"cpg_tick_us": {"p99": 150.0}}, True),
        ("cpg_tick_us", {"cpg_tick_us": {"p99": 250.0}}, False),
        ("sim_real_time_factor", {"sim_real_time_factor": {"value": 25.0}}, True),
        (
            "scheduler_lateness_ms",
            {"scheduler_lateness_ms": {"p99": 0.1, "max": 3.0, "missed_ticks": 0}},
            False,
        ),
        (
            "scheduler_lateness_ms",
            {"scheduler_lateness_ms": {"p99": 0.1, "max": 1.0, "missed_ticks": 1}},
            False,
        ),
        (
            "scheduler_lateness_ms",
            {"scheduler_lateness_ms": {"p99": 0.1, "max": 1.0, "missed_ticks": 0}},
            True,
        ),
    ],
)
def test_verdicts_compare_the_right_statistic(key, figures, met):
    assert benchmarks.verdict(key, figures)[2] is met


def test_replayed_ticks_must_send_the_run_s_commands():
    """cpg_tick_us replays a run's 50 Hz inputs; a tick that sends anything else fails it."""
    run = benchmarks.record_run(benchmarks.Path("configs/stairs.yaml"), 4.0)
    walking = [r for r in run.ticks if r.sent is not None and r.t_s > 3.0]
    assert len(walking) > 10
    timed = benchmarks.replay_ticks(run.scenario, run.observer, run.ticks, passes=2)
    assert timed["n"] == len(run.ticks)
    bad = walking[5]
    bad.sent = replace(bad.sent, position_rad=bad.sent.position_rad + 1e-12)
    with pytest.raises(RuntimeError, match="sent another command"):
        benchmarks.replay_ticks(run.scenario, run.observer, run.ticks, passes=1)
