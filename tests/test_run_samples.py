"""A run's 50 Hz accelerations are summarised as they come (count, mean, std, peak in constant
memory: hours of them on the robot hold nothing), the values kept only when asked for (an
experiment's trace), as float64."""

from __future__ import annotations

import numpy as np
import pytest

from daisy_runtime.runtime.summary import RunSummary, Samples


def test_samples_summarise_without_keeping_the_values():
    samples = Samples()
    assert len(samples) == 0 and not samples and not samples.kept
    assert (samples.mean, samples.std, samples.peak) == (0.0, 0.0, 0.0)
    values = np.abs(np.random.default_rng(3).normal(0.3, 0.2, size=20_000))
    for v in values:
        samples.append(float(v))
    assert len(samples) == 20_000 and not samples.kept
    assert samples.mean == pytest.approx(values.mean(), rel=1e-12)
    assert samples.std == pytest.approx(values.std(), rel=1e-12)
    assert samples.peak == values.max()
    with pytest.raises(RuntimeError, match="not kept"):
        np.asarray(samples)
    with pytest.raises(RuntimeError, match="not kept"):
        list(samples)


def test_kept_samples_keep_every_value_in_order_past_each_growth():
    samples = Samples()
    samples.keep()
    assert samples.kept and np.asarray(samples).shape == (0,)
    values = np.random.default_rng(3).normal(size=5000)
    for v in values:
        samples.append(float(v))
    assert len(samples) == 5000
    np.testing.assert_array_equal(np.asarray(samples), values)
    assert list(samples) == values.tolist()
    out = np.asarray(samples)
    out[0] = 99.0  # a copy: the series is not changed through it
    assert np.asarray(samples)[0] == values[0]
    assert samples.mean == pytest.approx(values.mean(), rel=1e-12)


def test_a_nan_spoils_every_statistic_as_it_did_numpy_s():
    samples = Samples()
    for v in (0.1, float("nan"), 0.3):
        samples.append(v)
    assert np.isnan(samples.mean) and np.isnan(samples.std) and np.isnan(samples.peak)


def test_keep_after_values_came_is_refused():
    samples = Samples()
    samples.append(1.0)
    with pytest.raises(RuntimeError, match="already came"):
        samples.keep()


class _Still:
    """An observer of a body that stands still at the origin."""

    def body_pose(self):
        return np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0])

    def fallen(self):
        return False

    def touchdown_counts(self):
        return 0, 0

    def goal(self):
        return None, ()

    def walking_started(self):
        pass

    def true_imu(self):
        return None


def test_the_summary_keys_are_the_series_statistics():
    summary = RunSummary("s", "adaptive", 1, _Still())
    out = summary.as_dict()  # nothing sampled: zeros, and None where there is no true IMU
    assert (out["body_acc_mean_mps2"], out["body_acc_std_mps2"], out["body_acc_peak_mps2"]) == (
        0.0,
        0.0,
        0.0,
    )
    assert out["body_acc_true_mean_mps2"] is None and out["body_acc_true_peak_mps2"] is None
    values = [0.1, 0.4, 0.25, 0.05]
    for v in values:
        summary.acc_samples.append(v)
        summary.acc_true_samples.append(v / 2)
    out = summary.as_dict()
    assert out["body_acc_mean_mps2"] == pytest.approx(np.mean(values), rel=1e-15)
    assert out["body_acc_std_mps2"] == pytest.approx(np.std(values), rel=1e-14)
    assert out["body_acc_peak_mps2"] == 0.4
    assert out["body_acc_true_peak_mps2"] == 0.2
    assert all(type(out[k]) is float for k in out if k.startswith("body_acc_"))
