"""Faults injected into the simulation: what the hardware would do wrong, in the fakes.

The scenario's `faults:` list (and `daisy-run --sim --fault KIND@T[:DURATION]`) schedules them;
`SimFaults` answers "is this fault on now" for the fake drivers and the world, which then
behave as the broken hardware would (daisy_runtime/apps/faults.py has the runtime's reactions):

    feedback_loss     the actuators' feedback stops arriving (the last message stays the newest)
    module_missing    one module does not answer the lookup: configure() fails
    feedback_latency  feedback arrives `latency_s` (0.3) late
    mstop             the M-stop is pressed: the modules stop driving and report it
    over_temperature  a module reports its thermal limit
    depth_stall       the depth camera delivers no frames
    depth_nan         frames carry NaN and inf pixels (`fraction`, 0.3, of them)
    depth_empty       frames carry no return at all
    odometry_jump     the pose jumps by `offset_m` (0.3) along x and stays there (relocalised)
    odometry_nan      the pose is NaN
    imu_nan           IMU samples are NaN
    cpu_stall         the process stops for `stall_s` (0.2): no task runs, the physics goes on
    shove             a push of `force_n` (100) on the body toward `direction_deg` (90: left)
    teleop_loss       the operator's link goes quiet: no new command arrives
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from daisy_runtime.config import FaultSpec
from daisy_runtime.config.faults import param, window


def _on(spec: FaultSpec, t_s: float) -> bool:
    start, end = window(spec)
    return start <= t_s < end


class SimFaults:
    """The scheduled faults, asked by kind and time."""

    def __init__(self, specs: list[FaultSpec], seed: int = 0):
        self.specs = list(specs)
        self.rng = np.random.default_rng([seed, 0xFA17])

    def __bool__(self) -> bool:
        return bool(self.specs)

    def active(self, kind: str, t_s: float) -> FaultSpec | None:
        """The first fault of `kind` on at `t_s`, if any."""
        on = self.all_active(kind, t_s)
        return on[0] if on else None

    def all_active(self, kind: str, t_s: float) -> list[FaultSpec]:
        """Every fault of `kind` on at `t_s` (they may overlap)."""
        return [s for s in self.specs if s.kind == kind and _on(s, t_s)]

    def wrap_task(self, clock: Callable[[], float]):
        """A Runtime `wrap_task` that skips every task while a cpu_stall is on (`clock`: the
        simulated time): the process stands still, the world does not."""

        def wrap(name, run):
            def stalled(t_s: float) -> None:
                if self.active("cpu_stall", clock()) is None:
                    run(t_s)

            return stalled

        return wrap

    def wrap_teleop(self, source, clock: Callable[[], float]):
        """The teleop source as a lost link makes it: while a teleop_loss is on, nothing new
        arrives (the newest command before it stays the newest, and expires)."""
        faults = self

        class Lossy:
            name = source.name

            def __init__(self):
                self._last = None

            def latest(self, now_s: float):
                if faults.active("teleop_loss", clock()) is None:
                    self._last = source.latest(now_s)
                return self._last

        return Lossy()

    # --- what the world and the fakes do with them ---

    def body_force(self, t_s: float, yaw_rad: float) -> np.ndarray | None:
        """The shove's world force (N, 3) on the body now, or None."""
        spec = self.active("shove", t_s)
        if spec is None:
            return None
        heading = yaw_rad + math.radians(param(spec, "direction_deg"))
        f = param(spec, "force_n")
        return np.array([f * math.cos(heading), f * math.sin(heading), 0.0])

    def depth(self, t_s: float, depth_m: np.ndarray) -> np.ndarray | None:
        """The frame the faulty camera delivers instead (None: no frame at all)."""
        if self.active("depth_stall", t_s) is not None:
            return None
        if self.active("depth_empty", t_s) is not None:
            return np.zeros_like(depth_m)
        spec = self.active("depth_nan", t_s)
        if spec is not None:
            out = depth_m.copy()
            hit = self.rng.random(out.shape) < param(spec, "fraction")
            out[hit] = np.where(self.rng.random(int(hit.sum())) < 0.5, np.nan, np.inf)
            return out
        return depth_m

    def odometry_offset(self, t_s: float) -> np.ndarray:
        """The sum of every jump so far (each moves the pose and stays), along x (m)."""
        jumps = [s for s in self.specs if s.kind == "odometry_jump" and window(s)[0] <= t_s]
        return np.array([sum(param(s, "offset_m") for s in jumps), 0.0, 0.0])
