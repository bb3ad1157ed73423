"""What the simulated robot measures after each physics step, and the links it reaches the
drivers over.

- `measure`: one compiled pass after each physics step: the joints' positions, speeds and
  torques, the body IMU site's sensors, the base's pose (one array; the channels' samples are
  views of it) and whether a foot's contact changed or the chassis touches. One call instead of
  a dozen array operations: the physics steps at 200 Hz, several hundred times real time.
- `Latency`, `Channel`: a link's delay and jitter, and the samples that become readable after it.
"""

from __future__ import annotations

import collections
import threading

import numpy as np

from daisy_runtime.core.kernels import kernel

_EPS = 1e-9
_DRAWS_AHEAD = 256  # a link's jitter draws per call of its generator

# the layout of `measure`'s values: feedback (rad, rad/s, N m), the IMU site (wxyz, rad/s,
# m/s^2), the base (m, wxyz), world frame
JOINT_Q, JOINT_V, JOINT_TAU = slice(0, 18), slice(18, 36), slice(36, 54)
IMU_QUAT, IMU_GYRO, IMU_ACC = slice(54, 58), slice(58, 61), slice(61, 64)
BASE_POS, BASE_QUAT = slice(64, 67), slice(67, 71)
CHASSIS_TOUCHES, FEET_CHANGED = 1, 2  # `measure`'s contact bits


@kernel()
def measure(joint_q, joint_v, force, sensordata, imu_adr, base_pos, base_quat, touch, in_contact):
    """(values (71,), contacts) after a physics step: values as the module's layout (joint_q,
    joint_v, force (18,) each; the IMU's quaternion, gyro and accelerometer at sensordata's
    addresses imu_adr (3,); the base's base_pos (3,) and base_quat (4,)); contacts: the
    CHASSIS_TOUCHES bit when touch[6] (the chassis' touch sensor) reads a force, FEET_CHANGED
    when touch[:6] > 0 differs from in_contact (6,) bool."""
    out = np.empty(71)
    for i in range(18):
        out[i], out[18 + i], out[36 + i] = joint_q[i], joint_v[i], force[i]
    for i in range(4):
        out[54 + i] = sensordata[imu_adr[0] + i]
        out[67 + i] = base_quat[i]
    for i in range(3):
        out[58 + i] = sensordata[imu_adr[1] + i]
        out[61 + i] = sensordata[imu_adr[2] + i]
        out[64 + i] = base_pos[i]
    contacts = CHASSIS_TOUCHES if touch[6] > 0.0 else 0
    for leg in range(6):
        if (touch[leg] > 0.0) != in_contact[leg]:
            contacts |= FEET_CHANGED
            break
    return out, contacts


class Latency:
    """A link's delay (s): `latency_s`, plus up to `jitter_s` more (uniform) with realistic
    physics; a sample never overtakes the one sent before it."""

    def __init__(self, latency_s: float, jitter_s: float = 0.0, rng=None):
        self.latency_s, self.jitter_s, self._rng = latency_s, jitter_s, rng
        self._last = -np.inf
        self._extra: list[float] = []  # drawn ahead, in batches: the same draws, one call each

    def arrival(self, stamp_s: float) -> float:
        extra = 0.0
        if self.jitter_s > 0:
            if not self._extra:
                self._extra = self._rng.uniform(0.0, self.jitter_s, _DRAWS_AHEAD).tolist()[::-1]
            extra = self._extra.pop()
        self._last = max(self._last, stamp_s + self.latency_s + extra)
        return self._last


class Channel:
    """Samples that become readable after their link's latency."""

    def __init__(self, latency: Latency, maxlen: int = 64):
        self.latency = latency
        self._queue: collections.deque = collections.deque(maxlen=maxlen)
        self._latest = None
        self._lock = threading.Lock()  # real time: several task threads read one channel

    def push(self, stamp_s: float, sample) -> None:
        with self._lock:
            self._queue.append((self.latency.arrival(stamp_s), sample))

    def latest(self, now_s: float):
        """The newest sample visible at now_s (or the last one seen), None before the first."""
        with self._lock:
            while self._queue and self._queue[0][0] <= now_s + _EPS:
                self._latest = self._queue.popleft()[1]
            return self._latest
