"""The command gate: nothing non-finite, out of limits, too far from the last command or too
fast reaches the actuators; every intervention is counted and logged once per joint."""

from __future__ import annotations

import dataclasses
import logging

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from daisy_runtime.core.command_gate import CommandGate

NAMES = [f"J{i}" for i in range(18)]


def gate(**kw) -> CommandGate:
    return CommandGate(np.full(18, -1.5), np.full(18, 1.5), NAMES, **kw)


def test_non_finite_targets_hold_the_last_good_command():
    g = gate()
    assert g.check(np.full(18, np.nan), 0.0) is None, "nothing safe yet: send nothing"
    good = g.check(np.zeros(18), 0.02)
    bad = np.zeros(18)
    bad[3] = np.inf
    np.testing.assert_array_equal(g.check(bad, 0.04), good)
    assert g.counts.nan_commands == 2


def test_positions_are_clamped_to_the_limits_and_logged_once(caplog):
    g = gate()
    q = np.zeros(18)
    q[5] = 2.0
    with caplog.at_level(logging.WARNING):
        for t in range(3):
            out = g.check(q, t * 0.02)
    assert out[5] == 1.5 and g.counts.limit_violations == 3
    assert sum("J5 target" in r.message for r in caplog.records) == 1


def test_a_jump_reaches_the_joints_as_bounded_steps(caplog):
    g = gate(max_step_rad=0.1)
    g.check(np.zeros(18), 0.0)
    target = np.zeros(18)
    target[0] = 0.35
    steps = [g.check(target, 0.02 * (k + 1))[0] for k in range(5)]
    np.testing.assert_allclose(steps, [0.1, 0.2, 0.3, 0.35, 0.35])
    assert g.counts.step_limited == 3


def test_the_counts_a_snapshot_holds_stay_those_of_its_tick():
    """The gait snapshot holds the gate's counts by reference: the gate replaces them as it
    counts, it never changes the ones handed out."""
    g = gate(max_step_rad=0.1)
    g.check(np.zeros(18), 0.0)
    held = g.counts
    g.check(np.full(18, 0.35), 0.02)  # 18 joints step-limited
    assert held.step_limited == 0 and g.counts.step_limited == 18
    with pytest.raises(dataclasses.FrozenInstanceError):
        held.step_limited = 1  # type: ignore[misc]


def test_velocities_are_clamped_and_non_finite_ones_zeroed():
    g = gate(v_max=2.0)
    v = np.zeros(18)
    v[[1, 2, 3]] = [3.0, -5.0, np.nan]
    out = g.velocity(v, 0.0)
    assert out[1] == 2.0 and out[2] == -2.0 and out[3] == 0.0
    assert g.counts.velocity_limited == 3


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.lists(
            st.one_of(st.floats(-10.0, 10.0), st.sampled_from([np.nan, np.inf, -np.inf])),
            min_size=18,
            max_size=18,
        ),
        min_size=1,
        max_size=20,
    )
)
def test_whatever_comes_in_what_goes_out_is_finite_in_limits_and_bounded(commands):
    g = gate(max_step_rad=0.1, v_max=2.0)
    last = None
    for k, q in enumerate(commands):
        out = g.check(np.array(q), 0.02 * k)
        if out is None:
            continue
        assert np.all(np.isfinite(out)) and np.all(np.abs(out) <= 1.5)
        if last is not None:
            assert np.all(np.abs(out - last) <= 0.1 + 1e-12)
        v = g.velocity(np.array(q), 0.02 * k)
        assert np.all(np.isfinite(v)) and np.all(np.abs(v) <= 2.0)
        last = out
