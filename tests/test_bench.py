"""daisy-bench: every goal judged and written, the baselines measured as they say (no timing
is asserted: figures are machine-bound)."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from daisy_runtime.apps import bench_baselines, bench_goals, bench_realtime, benchmarks
from daisy_runtime.apps.bench import main
from daisy_runtime.core import kernels
from daisy_runtime.planning.potential_field import FieldSpec, brute_force_potential


@pytest.mark.slow
def test_quick_bench_judges_every_goal_and_strict_says_so(tmp_path, capsys):
    """Every goal's figure measured, with its goal and verdict; --strict exits 1 exactly when
    one is not met; the information figures beside them. No figure of the machine is judged
    here, so it runs beside other tests (the `slow` pass), not alone."""
    out = tmp_path / "bench.json"
    code = main(["--quick", "--strict", "--json", str(out)])
    figures = json.loads(out.read_text())
    verdicts = []
    for key, (cmp, goal, _why) in bench_goals.GOALS.items():
        top, _, part = key.partition(".")
        entry = figures[top][part] if part else figures[top]
        value = entry["value"]
        assert isinstance(value, float) and math.isfinite(value), (key, value)
        assert value > 0 or key == "rss_growth_mb_per_h", (key, value)  # a slope: any sign
        assert entry["goal"] == f"{cmp} {goal:g}"
        met = value <= goal if cmp == "<=" else value >= goal
        assert entry["verdict"] == ("met" if met else "not met"), key
        verdicts.append(met)
    assert code == (0 if all(verdicts) else 1)
    for key in ("field_build_reference_ms", "cpg_tick_in_run_us", "cpg_tick_paced_us"):
        assert figures[key]["n"] > 0
    tick = figures["cpg_tick_us"]  # replayed ticks: warm-up pass dropped, every tick timed
    assert tick["passes"] >= 1 and tick["n"] == tick["passes"] * tick["ticks_per_pass"]
    ratio = figures["scheduler_lateness_ratio"]
    assert len(ratio["windows"]) == 5  # alternating runtime and bare windows of one length
    for w in ratio["windows"]:
        assert (
            w["runtime"]["n"] >= 0.9 * w["window_s"] * 50
            and w["bare"]["n"] >= w["runtime"]["n"] - 2
        )
    assert figures["scheduler_lateness_ms"]["ticks"] >= 5 * 400
    sim = figures["sim_overhead_ratio"]
    assert sim["bare_before"]["timestep_s"] == 0.005  # the stairs' own timestep, pinned
    assert sim["value"] == pytest.approx(
        sim["bare_real_time_factor"] / sim["runtime_real_time_factor"]
    )
    floor = sim["compiled_floor"]  # what is compiled of a tick: below the tick, above bare
    assert set(floor["parts_us_per_tick"]) == {"kernels", "mj_step", "mj_multiRay"}
    assert floor["us_per_tick"] == pytest.approx(sum(floor["parts_us_per_tick"].values()))
    assert floor["ratio"] == pytest.approx(floor["us_per_tick"] / floor["bare_us_per_tick"])
    assert 1.0 < floor["ratio"] < sim["value"]
    assert figures["cpg_tick_overhead_ratio"]["kernel_calls_per_tick"] >= 3
    cpu = figures["cpu_core_fraction"]
    assert set(cpu["excluded_cpu_s"]) >= {"physics", "sim-hebi-feedback"}  # the rehearsal's
    assert 0 < cpu["value"] < cpu["process_core_fraction"]
    cold = figures["cold_start_s"]
    assert cold["kernels"] == kernels.mode()[0]  # as installed: built ahead of time, or not
    if cold["kernels"] == "jit":
        assert cold["value"] > cold["warm_start_s"]  # the empty cache compiled what warm loads
    stream = figures["command_stream"]  # the rehearsal's 200 Hz stream
    assert stream["interval_ms"]["n"] > 0 and stream["latency_ms"]["n"] > 0
    jitter = figures["command_stream_jitter_ratio"]  # against the messages it is sent from
    assert jitter["command_p99_ms"] == stream["jitter_ms"]["p99"]
    assert jitter["feedback_p99_ms"] == stream["feedback_jitter_ms"]["p99"]
    assert figures["rss_growth_mb_per_h"]["samples"] >= 8
    assert figures["map_update_ms"]["points"] > 50_000  # a full-resolution frame
    printed = capsys.readouterr().out
    for key in bench_goals.GOALS:
        assert key in printed  # each judged figure printed beside its goal


@pytest.mark.parametrize(
    ("figures", "verdict"),
    [
        ({"sim_overhead_ratio": {"value": 2.5}}, "met"),
        ({"sim_overhead_ratio": {"value": 3.5}}, "not met"),
        ({"sim_overhead_ratio": {}}, "not measured"),
        ({}, "not measured"),
    ],
)
def test_a_goal_s_verdict_compares_its_value(figures, verdict):
    rows = {key: v for key, _, _, v in bench_goals.judge(figures)}
    assert rows["sim_overhead_ratio"] == verdict
    assert rows["cold_start_s"] == "not measured"
    if figures.get("sim_overhead_ratio"):
        assert figures["sim_overhead_ratio"].get("verdict", "not measured") == verdict
    assert not bench_goals.all_met(bench_goals.judge(figures))  # a goal not measured is not met


def test_a_ratio_of_fast_figures_is_floored():
    assert bench_baselines.floored_ratio(0.0, 0.0) == 1.0  # 0 against 0: the same
    assert bench_baselines.floored_ratio(0.9, 0.4) == pytest.approx(2.0)


def test_lateness_windows_alternate_and_take_medians():
    """Runtime then bare in each window, the bare for as long as the runtime ran; medians of
    the per-window tails; the ratio floored."""
    order = []
    runs = iter([np.full(100, 1.0), np.full(100, 3.0), np.full(100, 2.0)])

    def run():
        order.append("runtime")
        return next(runs), 2.5

    def bare(seconds):
        order.append(("bare", seconds))
        return np.zeros(100)

    out = bench_baselines.lateness_windows(3, bare, run)
    assert order == ["runtime", ("bare", 2.5)] * 3
    assert out["p99"]["runtime_ms"] == 2.0 and out["p99"]["bare_ms"] == 0.0
    assert out["p99"]["value"] == pytest.approx(2.1 / 0.1)


@pytest.mark.wallclock
def test_the_bare_loop_is_the_scheduler_s_own_and_on_time():
    """The baseline thread keeps the 50 Hz grid: as many ticks as the window holds, and the
    lateness of a loop that does nothing stays small against the period."""
    samples, fifo = bench_baselines.bare_lateness(50.0, 1.0, None, 0.0005)
    assert 49 <= samples.size <= 50
    assert np.median(samples) < 5.0  # ms, against a 20 ms period on a shared machine
    assert fifo == {}  # no priority asked


def test_kernel_calls_are_recorded_with_their_arguments_and_restored():
    """Each compiled call from Python is recorded with a copy of its arguments taken before it
    runs (what the call then writes in place does not reach the record), and calls after the
    recording are not recorded."""
    from daisy_runtime.planning import potential_field

    kernel = potential_field._gaussian_row  # fills `out` in place
    out = np.full(9, -1.0)
    calls: list = []
    with bench_baselines.kernel_calls_recorded(calls):
        kernel(out, 4, 0.5)
    kernel(out, 4, 0.5)
    # built ahead of time, the entry the arguments chose is recorded, not the choosing
    target = kernel.entry((out, 4, 0.5)) if hasattr(kernel, "entry") else kernel
    assert len(calls) == 1 and calls[0][0] is target
    recorded = calls[0][1][0]
    assert recorded is not out and np.all(recorded == -1.0) and out[4] == 1.0
    assert len(bench_baselines.time_calls([calls, calls])) == 2
    np.testing.assert_array_equal(recorded, out)  # replayed: the same call, the same result


def test_kernel_time_is_summed_on_the_opening_thread_only_and_restored():
    """kernel_time_summed counts each compiled call the opening thread makes while it is open,
    with the call's own result; another thread's calls and calls after it are not counted."""
    import threading

    from daisy_runtime.planning import potential_field

    kernel = potential_field._gaussian_row  # fills `out` in place
    timed, plain = np.full(9, -1.0), np.full(9, -1.0)
    acc: dict = {}
    with bench_baselines.kernel_time_summed(acc):
        kernel(timed, 4, 0.5)
        kernel(timed, 2, 0.5)
        other = threading.Thread(target=kernel, args=(np.zeros(9), 4, 0.5))
        other.start()
        other.join()
    kernel(plain, 4, 0.5)
    kernel(plain, 2, 0.5)
    assert acc["kernel_calls"] == 2 and acc["kernels"] > 0
    np.testing.assert_array_equal(timed, plain)  # the calls ran, as without the timing


def test_mujoco_calls_are_timed_on_the_opening_thread_only_and_restored():
    import threading

    import mujoco

    from daisy_runtime.sim import bare_physics

    model = mujoco.MjModel.from_xml_string(
        "<mujoco><worldbody><body><freejoint/><geom size='0.1'/></body></worldbody></mujoco>"
    )
    data = mujoco.MjData(model)
    step = mujoco.mj_step
    acc: dict = {}
    with bare_physics.vendor_calls_timed(acc):
        other = threading.Thread(target=mujoco.mj_step, args=(model, mujoco.MjData(model)))
        other.start()
        other.join()
        assert acc["mj_step"] == 0.0  # another thread's step is not counted
        mujoco.mj_step(model, data)
    assert mujoco.mj_step is step and data.time == model.opt.timestep  # restored; it stepped
    assert acc["mj_step"] > 0 and acc["mj_multiRay"] == 0.0


def test_the_cpu_share_leaves_out_the_simulator_s_threads():
    """cpu_core_fraction: the process's CPU over the samples, less the simulator's threads'
    (a thread born after the first sample counts from zero)."""
    sampler = bench_realtime.ThreadCpuSampler()
    sampler.names = {1: "physics", 2: "sim-d435i"}
    sampler.samples = [(10.0, 5.0, {1: 1.0}), (12.0, 6.5, {1: 1.5, 2: 0.25})]
    out = sampler.result()
    assert out["excluded_cpu_s"] == {"physics": 0.5, "sim-d435i": 0.25}
    assert out["value"] == pytest.approx((1.5 - 0.75) / 2.0)
    assert out["process_core_fraction"] == pytest.approx(0.75)


def test_the_reference_is_eq7_built_the_paper_s_way():
    """The paper-style reference computes the same field (its gradient by finite differences)."""
    h = benchmarks.field_test_map(n=30, dangerous=40, seed=2)
    spec = FieldSpec(kind="height", threshold=0.03, eta_m2=0.02)
    p, dx, dy = benchmarks.paper_reference_field(h, 0.05, spec, 0.0)
    exact = brute_force_potential(h, (0.0, 0.0), 0.05, spec, 0.0, gradient=True)
    np.testing.assert_allclose(p, exact[0], rtol=1e-9, atol=1e-9 * exact[0].max())
    assert np.corrcoef(dx.ravel(), exact[1].ravel())[0, 1] > 0.9  # central differences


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
