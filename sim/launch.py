"""Everything `daisy-run --sim` needs, built from a scenario: world, drivers and observer.

The entry point wires these into the runtime; the runtime itself never imports the simulator.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np

from daisy_runtime.config import Scenario
from daisy_runtime.drivers.interface import DriverSet
from daisy_runtime.messages import ImuSample
from daisy_runtime.sim import mujoco_log
from daisy_runtime.sim.depth_artefacts import draw_mount_offset
from daisy_runtime.sim.depth_camera import DepthCameraSpec, RayCastDepth
from daisy_runtime.sim.fake_drivers import sim_drivers
from daisy_runtime.sim.model import BASE_BODY, CAMERA
from daisy_runtime.sim.servo import ServoGains
from daisy_runtime.sim.terrain import Terrain, build_terrain
from daisy_runtime.sim.world import SimWorld

# MuJoCo's warnings to logging, no MUJOCO_LOG.TXT: before any model is built (every entry point
# reaches the simulator through this module)
mujoco_log.install()
log = logging.getLogger(__name__)


class SimObserver:
    """Ground truth for the run summary (the controller never sees it)."""

    def __init__(self, world: SimWorld, terrain: Terrain):
        self.world = world
        self.terrain = terrain

    def body_pose(self) -> tuple[np.ndarray, np.ndarray]:
        return self.world.body_pose()

    def fallen(self) -> bool:
        return self.world.fallen()

    def touchdown_counts(self) -> tuple[int, int]:
        return self.world.touchdowns.count, self.world.touchdowns.dangerous

    def goal(self) -> tuple[float | None, tuple[tuple[str, float], ...]]:
        return self.terrain.goal_x_m, tuple((s.name, s.end_x_m) for s in self.terrain.stages)

    def walking_started(self) -> None:
        self.world.arm_fall_detection()

    def true_imu(self) -> ImuSample | None:
        """The IMU site's exact sample the IMU driver sees now (no noise, exact orientation)."""
        sample = self.world.imu.latest(self.world.time_s)
        if sample is None:
            return None
        quat, gyro, acc, stamp = sample
        return ImuSample(quat.copy(), gyro.copy(), acc.copy(), stamp)


@dataclass
class SimBackend:
    world: SimWorld
    terrain: Terrain
    drivers: DriverSet
    observer: SimObserver
    # for the Runtime's wrap_task: a cpu_stall fault stops every task (None without one)
    wrap_task: Callable | None = None


def depth_spec(scenario: Scenario) -> DepthCameraSpec:
    cam = scenario.robot.sensors.depth_camera
    sim = scenario.sim
    return DepthCameraSpec.d435i(
        height=sim.depth_height_px,
        noise_sigma_at_1m_m=sim.depth_noise_at_1m_m,
        range_min_m=cam.range_min_m,
        range_max_m=cam.range_max_m,
    )


def make_world(
    scenario: Scenario, seed: int, depth_camera: bool = True, gains: ServoGains | None = None
) -> SimWorld:
    """The simulated world of a scenario: its terrain (the box field drawn from `seed`), the
    robot in its rest pose, the depth camera's ray caster when asked for; `gains`: the servos'
    to start with (default: the robot's gains file)."""
    terrain = build_terrain(
        scenario.scenario.terrain, seed, foot_radius_m=scenario.robot.geometry.foot_radius_m
    )
    spec = depth_spec(scenario) if depth_camera else None
    # realistic: the D435i's artefacts, and the mount's calibration error drawn from the seed
    # (the ray caster renders from it; the drivers keep the robot file's nominal mount)
    realism = scenario.sim.depth_model if scenario.sim.sensors == "realistic" else None
    if realism is not None and realism.stereo_width_px is None:  # the robot's stream's stereo
        width = scenario.robot.sensors.depth_camera.stream[0]
        realism = realism.model_copy(update={"stereo_width_px": width})
    offset = draw_mount_offset(realism, seed) if realism is not None else None
    factory = (
        (
            lambda model: RayCastDepth(
                model, CAMERA, spec, BASE_BODY, realism=realism, mount_offset=offset
            )
        )
        if spec
        else None
    )
    world = SimWorld(scenario, terrain, seed, depth_renderer_factory=factory, gains=gains)
    world.depth_spec = spec
    world.depth_mount_offset = offset  # ground truth, for tests; None: the nominal mount
    return world


def make_sim(
    scenario: Scenario, seed: int, depth_camera: bool = True, on_stand: bool = False
) -> SimBackend:
    """The simulated robot on the scenario's terrain (the box field is drawn from `seed`);
    on_stand: the chassis held in the air (`--legs`)."""
    world = make_world(scenario, seed, depth_camera)
    if on_stand:
        world.put_on_stand()
    terrain, spec = world.terrain, world.depth_spec
    drivers = sim_drivers(world, spec.intrinsics() if spec else None)
    if scenario.robot.sensors.odometry == "legs":  # the runtime's kinematic odometry, no T265
        drivers.odometry = None
    stalls = any(f.kind == "cpu_stall" for f in scenario.faults)
    wrap = world.faults.wrap_task(lambda: world.time_s) if stalls else None
    return SimBackend(world, terrain, drivers, SimObserver(world, terrain), wrap)


FOOTHOLD_RGBA = {"predicted": (0.9, 0.2, 0.1, 0.8), "corrected": (0.1, 0.8, 0.2, 0.8)}
FOOTHOLD_RADIUS_M = 0.025


def draw_footholds(scn, predicted_xy_m, corrected_xy_m, perception) -> int:
    """The planner's predicted and corrected footholds ((6, 2) world xy each, or None) as
    spheres in the viewer's user scene `scn` (an MjvScene; replaces what was drawn there), at
    the ground height of the map in `perception` under each; returns how many were drawn. In the
    map's frame, which is the simulated world's up to the odometry's drift."""
    spots = []
    if predicted_xy_m is not None:
        spots += [("predicted", xy) for xy in predicted_xy_m]
    if corrected_xy_m is not None:
        spots += [("corrected", xy) for xy in corrected_xy_m]
    height_at = None if perception is None else perception.snapshot.height_at
    scn.ngeom = 0
    for kind, xy in spots:
        if not np.all(np.isfinite(xy)) or scn.ngeom >= scn.maxgeom:
            continue
        z = float(height_at(np.array([xy[0]]), np.array([xy[1]]))[0]) if height_at else 0.0
        z = 0.0 if not np.isfinite(z) else z
        mujoco.mjv_initGeom(
            scn.geoms[scn.ngeom],
            mujoco.mjtGeom.mjGEOM_SPHERE,
            np.full(3, FOOTHOLD_RADIUS_M),
            np.array([xy[0], xy[1], z + FOOTHOLD_RADIUS_M]),
            np.eye(3).ravel(),
            np.array(FOOTHOLD_RGBA[kind], dtype=np.float32),
        )
        scn.ngeom += 1
    return scn.ngeom


PHYSICS_POLL_S = 0.002  # the physics thread's sleep between catch-ups (wall clock)
BEHIND_WARN_RTF = 0.9  # a physics real-time factor under this is logged as a warning


def run_realtime(runtime, backend: SimBackend, duration_s: float, viewer: bool = False) -> dict:
    """Real-time clock: the physics follows the wall clock in its own thread (with MuJoCo's
    passive viewer when `viewer`, sim/viewer.py), the runtime's tasks run in theirs at absolute
    deadlines.

    The physics starts when the runtime has started (drivers active, kernels loaded), as in
    stepped runs: the simulated robot is not left to slump, uncommanded, for as long as the
    start-up takes (it made the stand-up begin from a pose that depended on the start-up's
    duration; from a slumped one the chassis could stay on the ground).

    The physics never waits for the viewer: it offers a frame after each catch-up and the viewer
    syncs one at most 30 times a second, only when the physics is on time (a slow renderer drops
    frames). The summary gets `physics`: `real_time_factor` (sim time the physics advanced over
    the wall time it ran), `lag_max_ms` (the furthest the sim time fell behind the wall clock
    after a catch-up), `wall_time_s`, and with the viewer `viewer_frames`, `viewer_dropped`
    (frames skipped for a late physics) and `viewer_rate_hz`. A physics thread's exception
    (a MuJoCo error in a step is `mujoco.FatalError`) is raised here as a RuntimeError."""
    import threading
    import time

    world = backend.world
    stop = threading.Event()
    failure: list[BaseException] = []
    pace: dict = {}

    def draw(scn) -> None:
        pred = runtime.planner.prediction
        draw_footholds(
            scn,
            None if pred is None else pred.foothold_xy_m,
            runtime.planner.corrected_xy_m,
            runtime.mapper.perception,
        )

    def physics() -> None:
        view = None
        try:
            if viewer:
                from daisy_runtime.sim.viewer import SimViewer

                view = SimViewer(world, draw)
            while not runtime.started.wait(0.01):
                if stop.is_set():
                    return
            wall0, sim0 = time.perf_counter(), world.time_s
            start = wall0 - sim0
            lag_max = 0.0
            while not stop.is_set():
                world.step_to(time.perf_counter() - start)
                wall = time.perf_counter()
                lag = wall - start - world.time_s
                lag_max = max(lag_max, lag)
                pace.update(wall_s=wall - wall0, sim_s=world.time_s - sim0, lag_max_s=lag_max)
                if view is not None and not view.frame(wall, lag):
                    runtime.request_stop("viewer closed")
                    view.close()
                    pace["viewer"] = view
                    view = None
                stop.wait(PHYSICS_POLL_S)
        except BaseException as exc:  # report in the caller's thread
            failure.append(exc)
            stop.set()
        finally:
            if view is not None:
                view.close()
                pace["viewer"] = view

    thread = threading.Thread(target=physics, name="physics", daemon=True)
    thread.start()
    try:
        summary = runtime.run_realtime(duration_s, stop_event=stop)
    finally:
        stop.set()
        thread.join(timeout=5.0)
    if failure:
        raise RuntimeError(f"physics thread failed: {failure[0]!r}") from failure[0]
    summary["physics"] = _pace_report(pace)
    return summary


def _pace_report(pace: dict) -> dict:
    """The physics thread's pace (see run_realtime), logged: a warning when it fell behind."""
    wall, sim = pace.get("wall_s", 0.0), pace.get("sim_s", 0.0)
    out = {
        "real_time_factor": round(sim / wall, 3) if wall > 0 else None,
        "lag_max_ms": round(1e3 * pace.get("lag_max_s", 0.0), 1),
        "wall_time_s": round(wall, 3),
    }
    view = pace.get("viewer")
    if view is not None:
        out.update(
            viewer_frames=view.frames,
            viewer_dropped=view.dropped,
            viewer_rate_hz=round(view.rate_hz(), 1),
        )
    rtf = out["real_time_factor"]
    level = logging.WARNING if rtf is not None and rtf < BEHIND_WARN_RTF else logging.INFO
    frames = (
        f"; viewer: {out['viewer_frames']} frames at {out['viewer_rate_hz']} Hz, "
        f"{out['viewer_dropped']} dropped for a late physics"
        if view is not None
        else ""
    )
    log.log(
        level,
        "physics held %sx real time over %.1f s of wall clock (lag at most %.0f ms)%s",
        rtf,
        wall,
        out["lag_max_ms"],
        frames,
    )
    return out
