"""`daisy-run --rehearse`: the robot path against a simulated robot, on the wall clock.

Everything the robot run uses runs as on Daisy (drivers/robot.py: `HebiActuators` with its
lookup, start-up checks and gains, the feedback handler, the command stream and lifetime, the
base modules' IMU, leg odometry, the D435i driver through pyrealsense2's `software_device`),
but the network is `sim/hebi_group.py`'s and the world is MuJoCo's, stepped in its own thread
to follow the wall clock from the moment the rehearsal is built (before the lookup). Faults are
scheduled on the runtime's clock (0 until the runtime starts), as `--sim` schedules them.
Distances and falls come from the world (ground truth).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from daisy_runtime.config import Scenario
from daisy_runtime.sim.hebi_group import SimLookup, simulated_network
from daisy_runtime.sim.launch import SimObserver, make_world
from daisy_runtime.sim.module_health import FAILING_MODULE
from daisy_runtime.sim.servo import ServoGains
from daisy_runtime.sim.world import SimWorld

# `--monitor --rehearse`: nothing commands the legs, so a hand moves leg 1's base joint, as the
# operator checking the table would (N m, s)
HAND_TORQUE_NM = 2.5
HAND_PERIOD_S = 2.0


@dataclass
class Rehearsal:
    world: SimWorld
    lookup: SimLookup
    observer: SimObserver
    camera_device: object | None  # a pyrealsense2 software_device fed from the world, or None
    wrap_task: Callable | None = None  # a cpu_stall stops every task (None without one)
    _thread: threading.Thread | None = None
    _stop: threading.Event | None = None
    failure: BaseException | None = None

    def start(self, hand: bool = False) -> None:
        """Physics on the wall clock from now (hand: move leg 1 as an operator would)."""
        self._stop = threading.Event()
        self._thread = threading.Thread(
            target=self._physics, args=(hand,), name="physics", daemon=True
        )
        self._thread.start()
        if self.camera_device is not None:
            self.camera_device.start()

    def received(self) -> dict:
        """What reached the simulated modules (the rehearsal's ground truth of what was sent):
        the summary's `network`."""
        g = self.lookup.group
        names = g.names
        return {
            "messages": g.messages,
            "motion_messages": g.motion_messages,
            "gains_messages": g.gains_messages,
            "led_messages": g.led_messages,
            "ignored_messages": g.ignored_messages,
            "position_commanded": [
                n for n, on in zip(names, g.position_commanded, strict=True) if on
            ],
        }

    def close(self) -> None:
        if self.camera_device is not None:
            self.camera_device.close()
        self.lookup.group.close()
        if self._stop is not None:
            self._stop.set()
            self._thread.join(timeout=5.0)

    def _physics(self, hand: bool) -> None:
        world = self.world
        try:
            start = time.perf_counter() - world.time_s
            while not self._stop.is_set():
                if hand:
                    with world.lock:
                        phase = 2.0 * 3.141592653589793 * world.time_s / HAND_PERIOD_S
                        world.data.qfrc_applied[world.joint_dof(0)] = HAND_TORQUE_NM * (
                            1.0 if (phase // 3.141592653589793) % 2 == 0 else -1.0
                        )
                world.step_to(time.perf_counter() - start)
                self._stop.wait(0.001)
        except BaseException as exc:  # reported by the caller
            self.failure = exc
            self._stop.set()


def make_rehearsal(
    scenario: Scenario,
    seed: int,
    runtime_clock: Callable[[], float],
    camera: bool,
    on_stand: bool = False,
) -> Rehearsal:
    """The simulated robot on the scenario's terrain, sitting in its rest pose, its modules
    with no gains until the driver sends them. `runtime_clock`: the time faults are scheduled
    on; camera: feed a software_device D435i from the world (the adaptive controller's)."""
    world = make_world(scenario, seed, depth_camera=camera, gains=ServoGains.off())
    world.fault_clock = runtime_clock
    if on_stand:
        world.put_on_stand()
    faults = world.faults
    missing = []
    if faults and faults.active("module_missing", runtime_clock()) is not None:
        missing = [scenario.robot.hebi.module_names[FAILING_MODULE]]
    lookup = simulated_network(world, seed, missing)
    device = None
    if camera:
        from daisy_runtime.sim.d435i_device import SimD435i

        device = SimD435i(world, scenario.robot.sensors.depth_camera)
    stalls = any(f.kind == "cpu_stall" for f in scenario.faults)
    wrap = world.faults.wrap_task(runtime_clock) if stalls else None
    return Rehearsal(world, lookup, SimObserver(world, world.terrain), device, wrap)
