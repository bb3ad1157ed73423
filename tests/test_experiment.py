"""daisy-experiment: the aggregation, the report, reproducibility and the command's errors."""

from __future__ import annotations

import json

import pytest

from daisy_runtime.apps import experiment


def _trial(controller, seed, success, failed, stages, acc_peak, goal=None, cut=0):
    return {
        "experiment": "stairs",
        "controller": controller,
        "seed": seed,
        "sweep": None,
        "summary": {
            "time_to_goal_s": goal,
            "success": success,
            "fell": False,
            "failed_footholds": failed,
            "touchdowns": 100,
            "control_hz": 50.0,
            "stage_times_s": stages,
            "body_acc_mean_mps2": 0.1,
            "body_acc_std_mps2": 0.02,
            "body_acc_peak_mps2": acc_peak,
            "step_limited": cut,
            "velocity_limited": 2 * cut,
        },
        "trace": {"body_acc_mps2_50hz": [0.1] * 99 + [acc_peak]},
    }


def test_aggregate_gives_table_iii_figures():
    trials = [
        _trial("adaptive", 1, True, 2, {"17deg": 50.0, "26deg": 80.0}, 1.0, 80.0),
        _trial("adaptive", 2, True, 4, {"17deg": 60.0, "26deg": 100.0}, 3.0, 100.0),
        _trial("open-loop", 1, False, 9, {"17deg": 70.0}, 5.0),
        _trial("open-loop", 2, False, 11, {}, 2.0),
    ]
    agg = experiment.aggregate(trials)
    a, o = agg["adaptive"], agg["open-loop"]
    assert a["stage_17deg_s"]["mean"] == pytest.approx(55.0)
    assert a["stage_26deg_s"]["mean"] == pytest.approx(35.0)  # 30 and 40 s: the part alone
    assert a["stage_26deg_s"]["std"] == pytest.approx(7.0710678)
    assert a["success_rate"] == 1.0 and o["success_rate"] == 0.0
    assert o["stage_17deg_success"] == 0.5 and o["stage_26deg_success"] == 0.0
    assert o["stage_26deg_s"]["mean"] is None
    assert o["failed_footholds"]["mean"] == 10.0 and o["failed_footholds_total"] == 20
    assert a["body_acc_peak_mps2"] == {"mean": 2.0, "max": 3.0}
    text = experiment.report("stairs", agg, 2, "1-2", 1.0)
    assert "| adaptive | 55.0 (7.1) | 100% | 35.0 (7.1) | 100% |" in text
    assert "| paper: open-loop | 151.2 (4.58) | 100% | 140.3 (30.62) | 60% |" in text
    assert "Differences from the paper and why" in text
    # the verdict says each claim as the numbers have it, worse included
    assert "- failed footholds (mean): adaptive 3 vs open loop 10: adaptive better" in text
    assert "- success rate: adaptive 1 vs open loop 0: adaptive better" in text
    assert (
        "- peak body acceleration (mean of the trials' peaks): adaptive 2 vs open loop "
        "3.5: adaptive better" in text
    )
    assert "not comparable" in text  # no open-loop trial reached the goal
    assert "- open-loop: 2 of 2 trials did not reach the goal: 2 out of time." in text
    assert "- adaptive: " not in text.split("Differences")[1]  # every adaptive trial got there


def test_verdict_says_worse_and_explains_gate_cuts():
    tilted = _trial("adaptive", 1, False, 2, {"17deg": 50.0}, 9.0, cut=40)
    tilted["summary"]["safety_events"] = [{"watchdog": "tilt", "tripped": True}]
    trials = [
        tilted,
        _trial("open-loop", 1, True, 5, {"17deg": 60.0, "26deg": 90.0}, 4.0, 90.0),
    ]
    agg = experiment.aggregate(trials)
    assert agg["adaptive"]["step_limited"]["mean"] == 40.0
    assert agg["adaptive"]["velocity_limited"]["mean"] == 80.0
    assert agg["adaptive"]["body_acc_p99_mps2"]["mean"] == pytest.approx(
        0.1 + 0.01 * 8.9
    )  # at index 98.01 of 100
    lines = experiment.verdict("stairs", agg)
    assert "- success rate: adaptive 0 vs open loop 1: adaptive WORSE" in lines
    assert any("peak body acceleration" in x and x.endswith("adaptive WORSE") for x in lines)
    assert any("failed footholds" in x and x.endswith("adaptive better") for x in lines)
    text = experiment.report("stairs", agg, 1, "1", 1.0)
    assert "| adaptive | 40.0 (0.0) | 80.0 (0.0) |" in text
    assert "- adaptive: 1 of 1 trials did not reach the goal: 1 tilt watchdog." in text


def test_sweep_overrides_name_what_is_wrong(stairs):
    key, values = experiment.parse_sweep("controller.zeta=0.25,0.5")
    assert key == "controller.zeta" and values == [0.25, 0.5]
    changed = experiment.with_override(stairs, key, 0.5)
    assert changed.controller.zeta == 0.5 and stairs.controller.zeta != 0.5
    with pytest.raises(
        ValueError,
        match=r"no key 'zeta_m4' in controller \(did you mean "
        r"controller.zeta\?\)",
    ):
        experiment.with_override(stairs, "controller.zeta_m4", 1e-4)  # the key before its rename
    with pytest.raises(ValueError, match="no key 'zetta' in controller"):
        experiment.with_override(stairs, "controller.zetta", 1.0)
    with pytest.raises(ValueError, match="controller.zeta=5000.0"):
        experiment.with_override(stairs, "controller.zeta", 5000.0)  # le=1000
    with pytest.raises(ValueError, match="KEY=V1,V2"):
        experiment.parse_sweep("controller.zeta")


def test_bad_sweep_exits_2_before_any_trial(tmp_path, capsys):
    code = experiment.main(
        [
            "obstacles",
            "--trials",
            "1",
            "--out",
            str(tmp_path / "x"),
            "--sweep",
            "controller.nope=1,2",
        ]
    )
    assert code == 2
    assert "no key 'nope' in controller" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def _strip_timing(doc: dict) -> dict:
    for t in doc["results"]:
        t.pop("timing")
    return doc


def test_two_trial_run_is_reproducible_and_writes_everything(tmp_path):
    """Two seeds per controller, short runs: the same seeds give the same results.json (wall
    times aside), whatever the number of workers."""
    args = ["obstacles", "--trials", "2", "--seed-base", "3", "--duration", "12"]
    assert experiment.main([*args, "--out", str(tmp_path / "a"), "--workers", "2"]) == 0
    assert experiment.main([*args, "--out", str(tmp_path / "b"), "--workers", "1"]) == 0
    a = json.loads((tmp_path / "a" / "results.json").read_text())
    b = json.loads((tmp_path / "b" / "results.json").read_text())
    assert [(t["controller"], t["seed"]) for t in a["results"]] == [
        ("open-loop", 3),
        ("open-loop", 4),
        ("adaptive", 3),
        ("adaptive", 4),
    ]
    assert all("wall_time_s" in t["timing"] for t in a["results"])
    assert _strip_timing(a) == _strip_timing(b)
    trace = a["results"][0]["trace"]
    assert len(trace["body_path"]) > 100 and trace["footholds"] and trace["body_acc_mps2_50hz"]
    assert set(a["aggregates"]) == {"open-loop", "adaptive"}
    assert a["aggregates"]["adaptive"]["trials"] == 2
    assert a["seeds_role"] == "development" and a["seeds"] == "3-4"
    assert len(a["commit"]) == 40 and isinstance(a["dirty"], bool)  # the checkout's HEAD
    report = (tmp_path / "a" / "report.md").read_text()
    assert "| open-loop |" in report and "| 83.2 | 10 | 50 |" in report
    for png in ("obstacles_paths.png", "obstacles_acceleration.png"):
        assert (tmp_path / "a" / png).read_bytes()[:4] == b"\x89PNG"


def test_sweep_on_ray_gives_what_the_pool_gives(tmp_path):
    """--ray (a local instance) and --sweep end to end: one value per row, the same trials as
    the process pool. Needs the `ray` extra (not installed in CI: skipped there)."""
    pytest.importorskip("ray")
    args = [
        "obstacles",
        "--trials",
        "1",
        "--duration",
        "6",
        "--sweep",
        "controller.max_step_m=0.01,0.03",
    ]
    assert experiment.main([*args, "--out", str(tmp_path / "ray"), "--ray"]) == 0
    assert experiment.main([*args, "--out", str(tmp_path / "pool"), "--workers", "2"]) == 0
    a = json.loads((tmp_path / "ray" / "results.json").read_text())
    b = json.loads((tmp_path / "pool" / "results.json").read_text())
    assert _strip_timing(a) == _strip_timing(b)
    assert sorted(a["aggregates"]) == sorted(
        f"{c} controller.max_step_m={v}" for c in experiment.CONTROLLERS for v in (0.01, 0.03)
    )
    assert "| adaptive controller.max_step_m=0.03 |" in (tmp_path / "ray" / "report.md").read_text()


def test_limit_cycle_writes_fig3(tmp_path):
    assert experiment.main(["limit-cycle", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "results.json").read_text())
    assert 0.0 < doc["settle_s"] < 2 * 3.1416  # converges within a period, as Fig. 3 shows
    assert (tmp_path / "limit_cycle.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (
            ["stairs", "--seed-base", "1010", "--trials", "2"],
            "reporting seeds: run them with --reporting",
        ),
        (
            ["obstacles", "--seed-base", "1990", "--trials", "20"],
            "obstacles experiment's reporting",
        ),
        (["stairs", "--reporting", "--trials", "5"], "--reporting runs seeds 1000-1019"),
        (["obstacles", "--reporting", "--seed-base", "1"], "--reporting runs seeds 2000-2019"),
    ],
)
def test_reporting_seeds_are_only_run_as_such(argv, words, capsys):
    """Nothing is tuned on the reported seeds by accident: asked for by hand they are refused,
    and --reporting runs exactly them."""
    with pytest.raises(SystemExit) as exc:
        experiment.main([*argv, "--duration", "1"])
    assert exc.value.code == 2 and words in capsys.readouterr().err


def test_the_reporting_seeds_are_fixed_and_apart_from_development():
    from daisy_runtime.apps.experiment_seeds import DEVELOPMENT_SEEDS, REPORTING_SEEDS, seed_problem

    assert REPORTING_SEEDS["stairs"] == range(1000, 1020)
    assert REPORTING_SEEDS["obstacles"] == range(2000, 2020)
    for kept in REPORTING_SEEDS.values():
        assert not set(kept) & set(DEVELOPMENT_SEEDS)
    assert seed_problem("stairs", 1000, 20, reporting=True) is None
    assert seed_problem("stairs", 1, 999, reporting=False) is None


def test_each_ablation_row_turns_its_mechanisms_off(stairs):
    from daisy_runtime.apps.experiment_ablation import ABLATIONS

    off = experiment.ablated(stairs, "paper")
    assert off.cpg.comoving_parameters is False and off.cpg.level_stance is False
    assert off.controller.descent_clearance_m == 0.0 and off.controller.safe_clearance_m == 0.0
    for name, overrides in ABLATIONS.items():
        row = experiment.ablated(stairs, name)
        changed = {k for k, _ in overrides}
        for key, value in overrides:
            section, field = key.split(".")
            assert getattr(getattr(row, section), field) == value, (name, key)
        # everything else is the scenario's
        for key in {k for o in ABLATIONS.values() for k, _ in o} - changed:
            section, field = key.split(".")
            assert getattr(getattr(row, section), field) == getattr(getattr(stairs, section), field)


def test_ablate_writes_the_table_with_a_row_per_mechanism(tmp_path):
    """`daisy-experiment obstacles --ablate` (one seed, short runs): the adaptive controller once
    per row, beside both controllers, and report.md's ablation table lists every row."""
    from daisy_runtime.apps.experiment_ablation import ABLATIONS

    out = tmp_path / "ablate"
    argv = ["obstacles", "--ablate", "--trials", "1", "--duration", "12", "--workers", "2"]
    assert experiment.main([*argv, "--out", str(out)]) == 0
    doc = json.loads((out / "results.json").read_text())
    rows = [(t["controller"], t["sweep"] and t["sweep"]["value"]) for t in doc["results"]]
    assert ("open-loop", None) in rows and ("adaptive", None) in rows
    assert sorted(v for c, v in rows if v is not None) == sorted(ABLATIONS)
    assert all(c == "adaptive" for c, v in rows if v is not None)
    report = (out / "report.md").read_text()
    table = report[report.index("## Ablation") :]
    for name in ABLATIONS:
        assert f"| adaptive, {name} |" in table
    assert "| open-loop |" in table and "| adaptive |" in table
