"""A run's 50 Hz accelerations are kept whole, as float64 (an hour of them is 1.4 MB per
series, not the 5.8 a Python list of floats takes)."""

from __future__ import annotations

import numpy as np

from daisy_runtime.runtime.summary import Samples


def test_samples_keep_every_value_in_order_past_each_growth():
    samples = Samples()
    assert len(samples) == 0 and not samples and np.asarray(samples).shape == (0,)
    values = np.random.default_rng(3).normal(size=5000)
    for v in values:
        samples.append(float(v))
    assert len(samples) == 5000
    np.testing.assert_array_equal(np.asarray(samples), values)
    assert list(samples) == values.tolist()
    out = np.asarray(samples)
    out[0] = 99.0  # a copy: the series is not changed through it
    assert np.asarray(samples)[0] == values[0]
