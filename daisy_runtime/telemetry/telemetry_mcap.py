"""The telemetry sink: MCAP files and the Foxglove live view, through foxglove-sdk.

`FoxgloveSink` turns the records of telemetry.py into messages on the channels listed there:
foxglove's well-known schemas where one fits (FrameTransforms, Grid, PointCloud, SceneUpdate,
protobuf-encoded), JSON with a JSON schema for the rest. One foxglove `Context` per sink binds
the channels to the MCAP writer and, with `live`, to a WebSocket server: both see every message.

Times: a record's t_s (s since the run began) becomes log_time = t0 + t_s in ns since the epoch,
t0 fixed by the first record (the wall clock then, less its t_s): in real time the log's clock
is the wall clock; in a stepped simulation, simulated time from the moment the run began.

Frames: `odom` (the odometry frame, the map's), `body`, `foot1`..`foot6` (the measured feet,
forward kinematics of the joint feedback), `camera` (the depth camera's optical frame).
Crash safety: `flush()` (called by the telemetry thread every FLUSH_PERIOD_S) closes the MCAP
chunk being written, so after a kill the file reads back to within that period.
"""

from __future__ import annotations

import time
from dataclasses import asdict
from pathlib import Path

import foxglove
import numpy as np
from foxglove.channels import (
    FrameTransformsChannel,
    GridChannel,
    PointCloudChannel,
    SceneUpdateChannel,
)
from foxglove.mcap import MCAPWriteOptions
from foxglove.messages import (
    Color,
    FrameTransform,
    FrameTransforms,
    Grid,
    LinePrimitive,
    LinePrimitiveLineType,
    PackedElementField,
    PackedElementFieldNumericType,
    Point3,
    PointCloud,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    Timestamp,
    Vector2,
    Vector3,
)
from scipy.spatial import ConvexHull, QhullError
from scipy.spatial.transform import Rotation

from daisy_runtime.config import Scenario
from daisy_runtime.core.robot_model import leg_geometry
from daisy_runtime.core.rotations import quat_to_matrix
from daisy_runtime.perception.depth import camera_points, leg_segments_body
from daisy_runtime.telemetry.telemetry import DEPTH_POINT_STRIDE, CpgTick, FootholdTick

LIVE_HOST = "127.0.0.1"
LIVE_PORT = 8765
CHUNK_BYTES = 256 * 1024  # MCAP chunk target; flush() closes one sooner (crash safety)
_F32 = PackedElementFieldNumericType.Float32
_IDENTITY = Quaternion(x=0.0, y=0.0, z=0.0, w=1.0)
_PREDICTED = Color(r=0.9, g=0.2, b=0.1, a=0.9)
_CORRECTED = Color(r=0.1, g=0.8, b=0.2, a=0.9)
_SUPPORT = Color(r=0.2, g=0.4, b=1.0, a=1.0)


def _array(n: int | None = None, items: str = "number") -> dict:
    schema: dict = {"type": "array", "items": {"type": items}}
    if n is not None:
        schema |= {"minItems": n, "maxItems": n}
    return schema


def _object(title: str, **properties) -> dict:
    return {
        "type": "object",
        "title": title,
        "properties": {"t_s": {"type": "number"}, **properties},
    }


JOINTS = _object(
    "daisy.Joints", position_rad=_array(18), velocity_rad_s=_array(18), effort_nm=_array(18)
)
JSON_SCHEMAS = {
    "/config": _object(
        "daisy.Config",
        scenario={"type": "object"},
        controller={"type": "string"},
        seed={"type": "integer"},
        start_epoch_s={"type": "number"},
    ),
    "/joints/command": JOINTS,
    "/joints/feedback": JOINTS,
    "/cpg": _object(
        "daisy.Cpg",
        phase_rad=_array(6),
        a=_array(6),
        b=_array(6),
        c_x=_array(6),
        c_y=_array(6),
        omega_rad_s=_array(6),
        stance=_array(6, "boolean"),
    ),
    "/imu": _object(
        "daisy.Imu",
        orientation_wxyz=_array(4),
        angular_velocity_rad_s=_array(3),
        linear_acceleration_mps2=_array(3),
    ),
    "/odometry": _object(
        "daisy.Odometry",
        position_m=_array(3),
        orientation_wxyz=_array(4),
        confidence={"type": "number"},
    ),
    "/gate": _object(
        "daisy.Gate",
        nan_commands={"type": "integer"},
        limit_violations={"type": "integer"},
        step_limited={"type": "integer"},
        velocity_limited={"type": "integer"},
    ),
    "/watchdog": _object(
        "daisy.Watchdog",
        watchdog={"type": "string"},
        tripped={"type": "boolean"},
        reaction={"type": "string"},
        detail={"type": "string"},
    ),
    "/scheduler": _object("daisy.Scheduler", tasks={"type": "array"}, telemetry={"type": "object"}),
    "/modules": _object(
        "daisy.Modules",
        mstop_pressed=_array(18, "boolean"),
        thermal_limited=_array(18, "boolean"),
        winding_temperature_c=_array(18),
        voltage_v=_array(18),
        locked_by_other=_array(18, "boolean"),
        held_by_us=_array(18, "boolean"),
        outside_limits=_array(18, "boolean"),
    ),
}


def _list(a) -> list:
    return np.asarray(a, dtype=float).round(6).tolist()


def _stamp(ns: int) -> Timestamp:
    return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def _quat(q_wxyz) -> Quaternion:
    w, x, y, z = (float(c) for c in q_wxyz)
    return Quaternion(x=x, y=y, z=z, w=w)


def _quat_of(r: np.ndarray) -> Quaternion:
    x, y, z, w = Rotation.from_matrix(r).as_quat()
    return Quaternion(x=float(x), y=float(y), z=float(z), w=float(w))


def _vec(p) -> Vector3:
    return Vector3(x=float(p[0]), y=float(p[1]), z=float(p[2]))


class FoxgloveSink:
    """MCAP file at `path` (None: none) and/or the live WebSocket server (`live`)."""

    def __init__(
        self,
        scenario: Scenario,
        controller: str,
        seed: int,
        path: Path | None = None,
        live: bool = False,
        live_host: str = LIVE_HOST,
        live_port: int = LIVE_PORT,
    ):
        if path is None and not live:
            raise ValueError("telemetry: nothing to write to (no log path and no live view)")
        self.scenario, self.controller, self.seed = scenario, controller, seed
        self.path = None if path is None else Path(path)
        self.context = foxglove.Context()
        self.writer = None
        self.server = None
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = foxglove.open_mcap(
                self.path,
                context=self.context,
                writer_options=MCAPWriteOptions(chunk_size=CHUNK_BYTES, profile="daisy"),
            )
        if live:
            self.server = foxglove.start_server(
                name="daisy-runtime", host=live_host, port=live_port, context=self.context
            )
        ctx = self.context
        self._json = {
            topic: foxglove.Channel(topic, schema=schema, context=ctx)
            for topic, schema in JSON_SCHEMAS.items()
        }
        self._tf = FrameTransformsChannel("/tf", context=ctx)
        self._scene_ch = SceneUpdateChannel("/footholds", context=ctx)
        self._elevation = GridChannel("/map/elevation", context=ctx)
        self._potential = GridChannel("/map/potential", context=ctx)
        self._points = PointCloudChannel("/depth/points", context=ctx)
        self._geom = leg_geometry(scenario.robot)
        self._t0_ns: int | None = None
        self._camera_tf: np.ndarray | None = None  # body <- camera, from the depth frames

    @property
    def live_port(self) -> int | None:
        return None if self.server is None else self.server.port

    # --- the Sink protocol ---

    def write(self, topic: str, t_s: float, payload) -> None:
        if self._t0_ns is None:
            self._t0_ns = time.time_ns() - int(t_s * 1e9)
        ns = self._t0_ns + int(round(t_s * 1e9))
        getattr(self, "_" + topic.strip("/").replace("/", "_"))(t_s, ns, payload)

    def flush(self) -> None:
        if self.writer is not None:
            self.writer.flush()

    def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    # --- encoders, one per record topic ---

    def _log(self, topic: str, ns: int, t_s: float, msg: dict) -> None:
        self._json[topic].log({"t_s": round(t_s, 6), **msg}, log_time=ns)

    def _config(self, t_s, ns, scenario: Scenario) -> None:
        self._log(
            "/config",
            ns,
            t_s,
            {
                "scenario": scenario.model_dump(mode="json"),
                "controller": self.controller,
                "seed": self.seed,
                "start_epoch_s": self._t0_ns / 1e9,
            },
        )

    def _cpg(self, t_s, ns, tick: CpgTick) -> None:
        if tick.command is not None:
            c = tick.command
            self._log(
                "/joints/command",
                ns,
                t_s,
                {
                    "position_rad": _list(c.position_rad),
                    "velocity_rad_s": _list(c.velocity_rad_s),
                    "effort_nm": _list(c.effort_nm),
                },
            )
        self._joints_feedback(t_s, ns, tick.feedback)
        p, out = tick.params, tick.output
        cpg = {"a": _list(p.a), "b": _list(p.b), "c_x": _list(p.c_x), "c_y": _list(p.c_y)}
        if out is not None:
            cpg |= {
                "phase_rad": _list(out.phase),
                "omega_rad_s": _list(out.omega),
                "stance": [bool(s) for s in out.stance],
            }
        self._log("/cpg", ns, t_s, cpg)
        if tick.imu is not None:
            self._imu(t_s, ns, tick.imu)

    def _joints_feedback(self, t_s, ns, fb) -> None:
        """An ActuatorFeedback (the 50 Hz task's, or `--monitor`'s)."""
        self._log(
            "/joints/feedback",
            ns,
            t_s,
            {
                "position_rad": _list(fb.position_rad),
                "velocity_rad_s": _list(fb.velocity_rad_s),
                "effort_nm": _list(fb.effort_nm),
            },
        )

    def _imu(self, t_s, ns, imu) -> None:
        self._log(
            "/imu",
            ns,
            t_s,
            {
                "orientation_wxyz": _list(imu.orientation_wxyz),
                "angular_velocity_rad_s": _list(imu.angular_velocity_rad_s),
                "linear_acceleration_mps2": _list(imu.linear_acceleration_mps2),
            },
        )

    def _footholds(self, t_s, ns, tick: FootholdTick) -> None:
        odo, stamp = tick.odometry, _stamp(ns)
        self._log(
            "/odometry",
            ns,
            t_s,
            {
                "position_m": _list(odo.position_m),
                "orientation_wxyz": _list(odo.orientation_wxyz),
                "confidence": float(odo.confidence),
            },
        )
        transforms = [
            FrameTransform(
                timestamp=stamp,
                parent_frame_id="odom",
                child_frame_id="body",
                translation=_vec(odo.position_m),
                rotation=_quat(odo.orientation_wxyz),
            )
        ]
        entities = []
        if tick.feedback is not None:
            g = self.scenario.robot.geometry
            feet_b = leg_segments_body(
                self._geom, tick.feedback.position_rad, g.mount_height_m, g.shoulder_height_m
            )[:, 2]
            transforms += [
                FrameTransform(
                    timestamp=stamp,
                    parent_frame_id="body",
                    child_frame_id=f"foot{i + 1}",
                    translation=_vec(f),
                    rotation=_IDENTITY,
                )
                for i, f in enumerate(feet_b)
            ]
            if tick.stance is not None and np.count_nonzero(tick.stance) >= 3:
                feet_w = feet_b @ quat_to_matrix(odo.orientation_wxyz).T + odo.position_m
                entities.append(
                    SceneEntity(
                        timestamp=stamp,
                        frame_id="odom",
                        id="support_polygon",
                        lines=[
                            LinePrimitive(
                                type=LinePrimitiveLineType.LineLoop,
                                thickness=0.01,
                                points=_hull(feet_w[np.asarray(tick.stance)]),
                                color=_SUPPORT,
                            )
                        ],
                    )
                )
        if self._camera_tf is not None:
            m = self._camera_tf
            transforms.append(
                FrameTransform(
                    timestamp=stamp,
                    parent_frame_id="body",
                    child_frame_id="camera",
                    translation=_vec(m[:3, 3]),
                    rotation=_quat_of(m[:3, :3]),
                )
            )
        self._tf.log(FrameTransforms(transforms=transforms), log_time=ns)
        z = float(odo.position_m[2]) - self.scenario.cpg.body_height_m
        for name, xy, color in (
            ("predicted", tick.predicted_xy_m, _PREDICTED),
            ("corrected", tick.corrected_xy_m, _CORRECTED),
        ):
            entities.append(
                SceneEntity(
                    timestamp=stamp,
                    frame_id="odom",
                    id=f"footholds_{name}",
                    spheres=[]
                    if xy is None
                    else [
                        SpherePrimitive(
                            pose=Pose(
                                position=Vector3(x=float(p[0]), y=float(p[1]), z=z),
                                orientation=_IDENTITY,
                            ),
                            size=Vector3(x=0.05, y=0.05, z=0.05),
                            color=color,
                        )
                        for p in np.asarray(xy)
                        if np.all(np.isfinite(p))
                    ],
                )
            )
        self._scene_ch.log(SceneUpdate(entities=entities), log_time=ns)

    def _map(self, t_s, ns, perception) -> None:
        snap = perception.snapshot
        self._elevation.log(
            _grid(ns, snap.origin_xy_m, snap.resolution_m, snap.height_m), log_time=ns
        )
        if perception.field is not None:
            f = perception.field
            self._potential.log(_grid(ns, f.origin_xy_m, f.resolution_m, f.p), log_time=ns)

    def _depth_points(self, t_s, ns, frame) -> None:
        pts = np.ascontiguousarray(camera_points(frame)[::DEPTH_POINT_STRIDE], dtype=np.float32)
        self._points.log(
            PointCloud(
                timestamp=_stamp(ns),
                frame_id="camera",
                pose=Pose(position=Vector3(), orientation=_IDENTITY),
                point_stride=12,
                data=pts.tobytes(),
                fields=[
                    PackedElementField(name=n, offset=4 * k, type=_F32) for k, n in enumerate("xyz")
                ],
            ),
            log_time=ns,
        )
        self._camera_tf = np.asarray(frame.body_from_camera, float)  # sent with /tf

    def _gate(self, t_s, ns, counts: dict) -> None:
        self._log("/gate", ns, t_s, counts)

    def _watchdog(self, t_s, ns, event) -> None:
        self._log("/watchdog", ns, t_s, asdict(event))

    def _scheduler(self, t_s, ns, stats: dict) -> None:
        self._log("/scheduler", ns, t_s, stats)

    def _modules(self, t_s, ns, status) -> None:
        """A ModuleStatus: the modules' own reports (the orientations go with /imu)."""
        out = {}
        for key in JSON_SCHEMAS["/modules"]["properties"]:
            if key != "t_s":
                value = np.asarray(getattr(status, key))
                out[key] = value.tolist() if value.dtype == bool else _list(value)
        self._log("/modules", ns, t_s, out)


def _grid(ns: int, origin_xy_m, resolution_m: float, values: np.ndarray) -> Grid:
    """A float32 Grid in `odom`, cell [0, 0] at origin; rows are y, columns x (NaN: unknown)."""
    v = np.ascontiguousarray(values, dtype=np.float32)
    rows, cols = v.shape
    return Grid(
        timestamp=_stamp(ns),
        frame_id="odom",
        pose=Pose(
            position=Vector3(x=float(origin_xy_m[0]), y=float(origin_xy_m[1]), z=0.0),
            orientation=_IDENTITY,
        ),
        column_count=cols,
        cell_size=Vector2(x=resolution_m, y=resolution_m),
        row_stride=4 * cols,
        cell_stride=4,
        fields=[PackedElementField(name="value", offset=0, type=_F32)],
        data=v.tobytes(),
    )


def _hull(points: np.ndarray) -> list[Point3]:
    """The support polygon: the convex hull of the grounded feet (world, m), in loop order;
    empty when they are collinear."""
    try:
        hull = ConvexHull(points[:, :2])
    except QhullError:
        return []
    return [Point3(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in points[hull.vertices]]
