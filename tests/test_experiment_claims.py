"""The claims judge (apps/experiment_claims.py): paired differences and the issue's gates."""

from __future__ import annotations

import json

import pytest

from daisy_runtime.apps.experiment_claims import judge, main, paired_difference


def _trial(controller, seed, **summary):
    base = {
        "success": True,
        "failed_footholds": 0,
        "body_acc_true_mean_mps2": 0.1,
        "body_acc_true_peak_mps2": 1.0,
        "controller_stats": {"descent_steps": 10, "clipped_steps": 1},
    }
    return {"controller": controller, "seed": seed, "summary": {**base, **summary}}


def test_paired_difference_pairs_by_seed_not_by_order():
    results = [
        _trial("open-loop", 2, body_acc_true_mean_mps2=0.30),
        _trial("open-loop", 1, body_acc_true_mean_mps2=0.20),
        _trial("adaptive", 1, body_acc_true_mean_mps2=0.10),
        _trial("adaptive", 2, body_acc_true_mean_mps2=0.30),
        _trial("adaptive", 3, body_acc_true_mean_mps2=0.0),  # no open-loop partner: left out
    ]
    mean, se, n = paired_difference(results, "body_acc_true_mean_mps2")
    assert n == 2 and mean == pytest.approx(-0.05) and se == pytest.approx(0.05)


def _verdicts(claims):
    return {c.claim: c.met for c in claims}


def test_box_field_gates():
    good = [_trial("open-loop", s, failed_footholds=4) for s in range(5)] + [
        _trial(
            "adaptive",
            s,
            failed_footholds=0.2 if s else 0,
            body_acc_true_mean_mps2=0.05 + 0.001 * s,
        )
        for s in range(5)
    ]
    v = _verdicts(judge("obstacles", "obstacles", good))
    assert v["adaptive failed footholds per run"] and v["adaptive failed footholds / open loop's"]
    assert v["adaptive mean acceleration lower, paired per seed"]
    assert not v["adaptive peak acceleration lower, paired per seed"], "equal peaks: not lower"
    bad = [_trial("open-loop", s, failed_footholds=4) for s in range(5)] + [
        _trial("adaptive", s, failed_footholds=1) for s in range(5)
    ]
    v = _verdicts(judge("obstacles", "obstacles", bad))
    assert not v["adaptive failed footholds per run"]
    assert not v["adaptive failed footholds / open loop's"]


def test_stairs_gates_against_the_papers_open_loop_figures():
    near = [
        _trial("open-loop", s, body_acc_true_mean_mps2=0.1, body_acc_true_peak_mps2=2.0)
        for s in range(4)
    ]
    far = [
        _trial("open-loop", s, body_acc_true_mean_mps2=0.3, body_acc_true_peak_mps2=6.0)
        for s in range(4)
    ]
    adaptive = [_trial("adaptive", s, success=s != 0) for s in range(4)]
    v = _verdicts(judge("stairs", "stairs", near + adaptive))
    assert v["open-loop mean acceleration vs the paper's 0.070"]
    assert v["open-loop peak acceleration (mean of trials) vs the paper's 1.06"]
    assert not v["adaptive success"], "3 of 4 is 75 %"
    v = _verdicts(judge("stairs", "stairs", far + adaptive))
    assert not v["open-loop mean acceleration vs the paper's 0.070"]
    assert not v["open-loop peak acceleration (mean of trials) vs the paper's 1.06"]
    assert v["clipped_fraction (adaptive)"] is True  # 1 of 10 steps


def test_extra_course_gates_and_the_cli(tmp_path, capsys):
    results = [_trial("open-loop", s, failed_footholds=4, success=s < 2) for s in range(4)] + [
        _trial("adaptive", s, failed_footholds=2) for s in range(4)
    ]
    v = _verdicts(judge("stairs_steep", None, results))
    assert v["adaptive success"] and v["adaptive success >= open loop's"]
    assert v["adaptive failed footholds / open loop's"]  # exactly half
    path = tmp_path / "results.json"
    path.write_text(
        json.dumps({"config": "x/stairs_steep.yaml", "seeds_role": "reporting", "results": results})
    )
    out = tmp_path / "claims.md"
    assert main([str(path), "--out", str(out)]) == 0
    assert "| stairs_steep | adaptive success | 100% | >= 95 % | met |" in out.read_text()
    (tmp_path / "bad.json").write_text("{}")
    assert main([str(tmp_path / "bad.json")]) == 2
    assert "not a daisy-experiment results file" in capsys.readouterr().err
