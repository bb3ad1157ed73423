"""Terrains for the MuJoCo simulator, built from the validated `scenario.terrain` config.

World frame: x forward (the robot's walking direction), y left, z up, metres. The ground in front
of the robot is at z = 0; the robot starts with its body origin at (0, 0) facing +x, and every
obstacle is kept out of the start disc of radius `START_RADIUS_M` (0.7 m) around the origin.

Each terrain is a set of static geoms (`Terrain.mjcf`, children of `<worldbody>`, every one of
`class="terrain"` so the scene's `<default class="terrain">` sets contact and friction) plus the
ground truth the experiments score against: `height(x, y)`, the top-surface height, and
`dangerous(x, y)`, whether a foot touchdown there is a failed foothold. Following the paper's
Section V:

* boxes (Table II): every cell more than 0.03 m above the ground is dangerous, so a box top is
  dangerous, and so is the ground within the foot radius of a box footprint (the foot would touch
  the box);
* stairs (Table III): cells where the map's gradient exceeds 0.03 are dangerous, i.e. the step
  edges; here the ground within `STAIR_EDGE_M` (0.05 m) plus the foot radius of any edge of a
  step's footprint (the nosing line, both on the upper tread and in front of the riser, and the
  side and far edges of the flight);
* flat ground and slopes have nothing dangerous.

No mujoco import here: this module only writes MJCF text.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from daisy_runtime.config import BoxField, FlatTerrain, Slope, Stairs

START_RADIUS_M = 0.7  # no obstacle inside this disc around the start (robot footprint ~0.6 m)
GROUND_SIZE_M = 50.0  # half-extent of the ground plane (m)
STAIRS_WIDTH_M = 3.0  # width of the stairs and of the slope along y (m)
STAIR_EDGE_M = 0.05  # dangerous band each side of a step edge, before the foot radius (m)
GOAL_ON_PLATFORM_M = 0.35  # stairs: the goal lies this far onto the top platform (m)
SLOPE_TOP_M = 1.0  # slope: flat top platform past course_length_m (uphill only) (m)
SLOPE_THICKNESS_M = 0.1  # thickness of the slope's rotated box (m)
PLACEMENT_TRIES_PER_BOX = 200  # box field: random placements tried per box before giving up
MAX_COVERAGE = 0.5  # box field: densities covering more than this cannot be placed at random


@dataclass(frozen=True)
class Stage:
    """A part of the course: done when the body origin's x passes `end_x_m` (m)."""

    name: str
    end_x_m: float


@dataclass(frozen=True)
class Box:
    """A solid vertical prism: footprint centre (m), full size along its own x, y and z (m),
    yaw about z (rad), bottom height (m). Its top is at `base_z_m + size_xyz[2]`."""

    center_xy: tuple[float, float]
    size_xyz: tuple[float, float, float]
    yaw_rad: float = 0.0
    base_z_m: float = 0.0

    @property
    def top_z_m(self) -> float:
        return self.base_z_m + self.size_xyz[2]

    def signed_distance(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed horizontal distance (m) from (x, y) to the footprint's outline: < 0 inside."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        dx, dy = x - self.center_xy[0], y - self.center_xy[1]
        qx = np.abs(c * dx + s * dy) - self.size_xyz[0] / 2
        qy = np.abs(-s * dx + c * dy) - self.size_xyz[1] / 2
        outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
        return outside + np.minimum(np.maximum(qx, qy), 0.0)


@dataclass(frozen=True)
class Ramp:
    """An inclined plane at `angle_rad` from height 0 at x0_m to x1_m (m), |y| <= half_width_m."""

    x0_m: float
    x1_m: float
    angle_rad: float
    half_width_m: float

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ramp surface height (m), -inf off the ramp."""
        on = (x >= self.x0_m) & (x <= self.x1_m) & (np.abs(y) <= self.half_width_m)
        return np.where(on, (x - self.x0_m) * math.tan(self.angle_rad), -np.inf)


@dataclass(frozen=True)
class Terrain:
    """A built terrain: MJCF geoms, the goal and stages, and the ground truth.

    kind: "flat" | "boxes" | "stairs" | "slope". mjcf: `<geom .../>` elements for `<worldbody>`.
    goal_x_m: success when the body origin's x reaches this (m). stages: () except for stairs.
    average_slope_deg: 0 for flat and boxes, rise over run of the whole flight for stairs, the
    angle for a slope. part_slopes_deg: stairs only, (stage name, rise over run of its treads).
    ground_z_m: height of the ground plane (m; below 0 only for a downhill slope). boxes: every
    solid prism (box field boxes, steps, slope run-up and top). ramp: the slope's inclined plane.
    danger_margin_m: the foot radius (boxes) or the edge band plus the foot radius (stairs).
    """

    kind: str
    mjcf: str
    goal_x_m: float
    stages: tuple[Stage, ...] = ()
    average_slope_deg: float = 0.0
    part_slopes_deg: tuple[tuple[str, float], ...] = ()
    ground_z_m: float = 0.0
    boxes: tuple[Box, ...] = ()
    ramp: Ramp | None = None
    danger_margin_m: float = 0.0

    def height(self, x, y) -> np.ndarray:
        """Ground-truth top-surface height (m) at world x, y (m, arrays broadcast together)."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        h = np.full(x.shape, self.ground_z_m)
        for box in self.boxes:
            h = np.where(box.signed_distance(x, y) <= 0.0, np.maximum(h, box.top_z_m), h)
        if self.ramp is not None:
            h = np.maximum(h, self.ramp.height(x, y))
        return h

    def dangerous(self, x, y) -> np.ndarray:
        """True where a foot touchdown at world x, y (m, arrays broadcast) is a failed foothold."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        out = np.zeros(x.shape, dtype=bool)
        for box in self.boxes:
            d = box.signed_distance(x, y)
            if self.kind == "boxes":  # the top and a foot radius around it
                out |= d <= self.danger_margin_m
            elif self.kind == "stairs":  # a band around the footprint's outline
                out |= np.abs(d) <= self.danger_margin_m
        return out


def build_terrain(cfg, seed: int, foot_radius_m: float = 0.025) -> Terrain:
    """Build the terrain of a `scenario.terrain` config (FlatTerrain, BoxField, Stairs or Slope).

    seed: the box field's placement (numpy default_rng); foot_radius_m: the foot's radius (m).
    Raises ValueError for a terrain that cannot be built, naming the config keys.
    """
    if isinstance(cfg, FlatTerrain):
        return Terrain("flat", _mjcf([_ground(0.0)]), goal_x_m=cfg.course_length_m)
    if isinstance(cfg, BoxField):
        boxes = _place_boxes(cfg, seed)
        geoms = [_ground(0.0)]
        geoms += [_box_geom(f"box_{i}", b, "0.8 0.5 0.2 1") for i, b in enumerate(boxes)]
        return Terrain(
            "boxes",
            _mjcf(geoms),
            goal_x_m=cfg.course_length_m,
            boxes=tuple(boxes),
            danger_margin_m=foot_radius_m,
        )
    if isinstance(cfg, Stairs):
        return _stairs(cfg, foot_radius_m)
    if isinstance(cfg, Slope):
        return _slope(cfg)
    raise TypeError(f"unknown terrain config {type(cfg).__name__}")


def _place_boxes(cfg: BoxField, seed: int) -> list[Box]:
    """Random sequential placement: centres uniform in the area, yaw uniform in [0, pi); a box
    overlapping an earlier one (separating-axis test) or the start disc is drawn again."""
    length, width = cfg.area_m
    n = round(cfg.boxes_per_m2 * length * width)
    size = tuple(float(v) for v in cfg.box_size_m)
    half = np.array(size[:2]) / 2
    coverage = cfg.boxes_per_m2 * size[0] * size[1]
    rng = np.random.default_rng(seed)
    centers = np.empty((0, 2))
    yaws = np.empty(0)
    boxes: list[Box] = []
    tries = 0
    while len(yaws) < n and coverage <= MAX_COVERAGE and tries < PLACEMENT_TRIES_PER_BOX * n:
        tries += 1
        c = rng.uniform((START_RADIUS_M, -width / 2), (START_RADIUS_M + length, width / 2))
        yaw = float(rng.uniform(0.0, math.pi))
        box = Box((float(c[0]), float(c[1])), size, yaw)
        if box.signed_distance(np.zeros(1), np.zeros(1))[0] < START_RADIUS_M:
            continue
        if _overlaps(c, yaw, half, centers, yaws):
            continue
        centers = np.vstack([centers, c])
        yaws = np.append(yaws, yaw)
        boxes.append(box)
    if len(yaws) < n:
        raise ValueError(
            f"scenario.terrain.boxes_per_m2 = {cfg.boxes_per_m2:g} on area_m = "
            f"[{length:g}, {width:g}] asks for {n} boxes of {size[0]:g} x {size[1]:g} m "
            f"(coverage {coverage:.0%}), but only {len(yaws)} fit without overlap after "
            f"{tries} random placements: lower boxes_per_m2 or enlarge area_m"
        )
    return boxes


def _overlaps(c, yaw, half, centers, yaws) -> bool:
    """Whether the rectangle (centre c, yaw, half sizes) overlaps any of the placed ones (same
    half sizes), by the separating-axis theorem; touching counts as overlapping."""
    if len(yaws) == 0:
        return False
    d = centers - c
    axes = [np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])]
    own = (
        np.stack([np.cos(yaws), np.sin(yaws)], axis=1),
        np.stack([-np.sin(yaws), np.cos(yaws)], axis=1),
    )
    separated = np.zeros(len(yaws), dtype=bool)
    for axis in [np.broadcast_to(a, d.shape) for a in axes] + list(own):
        ra = half[0] * np.abs(axis @ axes[0]) + half[1] * np.abs(axis @ axes[1])
        rb = half[0] * np.abs(np.sum(axis * own[0], 1)) + half[1] * np.abs(np.sum(axis * own[1], 1))
        separated |= np.abs(np.sum(d * axis, 1)) > ra + rb
    return bool(np.any(~separated))


def _stairs(cfg: Stairs, foot_radius_m: float) -> Terrain:
    """Step k is a solid box from z = 0 up to the k-th cumulative height, from its riser to the
    far end of the top platform (nested boxes, no overhangs); the last one carries the platform,
    which starts where the last tread would end."""
    if cfg.run_up_m < START_RADIUS_M:
        raise ValueError(
            f"scenario.terrain.run_up_m = {cfg.run_up_m:g} puts the first riser inside the "
            f"robot's start disc: it must be at least {START_RADIUS_M:g} m"
        )
    heights, treads = np.asarray(cfg.step_heights_m), np.asarray(cfg.tread_depths_m)
    risers = cfg.run_up_m + np.concatenate([[0.0], np.cumsum(treads)[:-1]])
    tops = np.cumsum(heights)
    platform_x = cfg.run_up_m + float(np.sum(treads))
    end_x = platform_x + cfg.platform_m
    boxes = tuple(
        Box(((x + end_x) / 2, 0.0), (end_x - x, STAIRS_WIDTH_M, float(z)))
        for x, z in zip(risers, tops, strict=True)
    )
    rgba = ("0.55 0.55 0.6 1", "0.7 0.7 0.75 1")
    geoms = [_ground(0.0)] + [_box_geom(f"step_{k}", b, rgba[k % 2]) for k, b in enumerate(boxes)]
    goal = platform_x + GOAL_ON_PLATFORM_M

    def slope(part: slice) -> float:
        return math.degrees(math.atan2(float(np.sum(heights[part])), float(np.sum(treads[part]))))

    if len(heights) > 3:  # the paper's two parts: the first three steps, then the rest
        stages = (Stage("17deg", float(risers[3])), Stage("26deg", goal))
        parts = (("17deg", slope(slice(0, 3))), ("26deg", slope(slice(3, None))))
    else:
        stages = (Stage("17deg", goal),)
        parts = (("17deg", slope(slice(None))),)
    return Terrain(
        "stairs",
        _mjcf(geoms),
        goal_x_m=goal,
        stages=stages,
        average_slope_deg=slope(slice(None)),
        part_slopes_deg=parts,
        boxes=boxes,
        danger_margin_m=STAIR_EDGE_M + foot_radius_m,
    )


def _slope(cfg: Slope) -> Terrain:
    """Flat run-up to x = 0.7 m, then an inclined plane (a rotated box) up to course_length_m.
    Uphill, a flat top platform of SLOPE_TOP_M follows; downhill the ground plane lies at the
    bottom height and the run-up is a box from there up to z = 0."""
    x0, x1 = START_RADIUS_M, cfg.course_length_m
    if x1 <= x0:
        raise ValueError(
            f"scenario.terrain.course_length_m = {x1:g} must exceed the {x0:g} m flat run-up"
        )
    a = math.radians(cfg.angle_deg)
    if abs(a) < 1e-9:
        return Terrain("slope", _mjcf([_ground(0.0)]), goal_x_m=x1)
    h1 = (x1 - x0) * math.tan(a)
    hw = STAIRS_WIDTH_M / 2
    ramp = Ramp(x0, x1, a, hw)
    t = SLOPE_THICKNESS_M
    n = np.array([-math.sin(a), 0.0, math.cos(a)])  # normal of the top face
    center = np.array([(x0 + x1) / 2, 0.0, h1 / 2]) - t / 2 * n
    size = ((x1 - x0) / (2 * math.cos(a)), hw, t / 2)
    quat = (math.cos(a / 2), 0.0, -math.sin(a / 2), 0.0)  # pitch -a about y: +x rises by a
    geoms = [
        f'<geom name="ramp" class="terrain" type="box" pos="{_f(center)}" size="{_f(size)}" '
        f'quat="{_f(quat)}" rgba="0.6 0.6 0.5 1"/>'
    ]
    if h1 > 0:
        ground = 0.0
        boxes = (Box((x1 + SLOPE_TOP_M / 2, 0.0), (SLOPE_TOP_M, 2 * hw, h1)),)
        names = ("top",)
    else:
        ground = h1
        back = -GROUND_SIZE_M / 2
        boxes = (Box(((back + x0) / 2, 0.0), (x0 - back, 2 * hw, -h1), base_z_m=h1),)
        names = ("run_up",)
    geoms = [_ground(ground)] + geoms
    geoms += [_box_geom(nm, b, "0.6 0.6 0.5 1") for nm, b in zip(names, boxes, strict=True)]
    return Terrain(
        "slope",
        _mjcf(geoms),
        goal_x_m=x1,
        average_slope_deg=cfg.angle_deg,
        ground_z_m=ground,
        boxes=boxes,
        ramp=ramp,
    )


def _f(values) -> str:
    return " ".join(f"{float(v):.12g}" for v in np.ravel(values))


def _ground(z: float) -> str:
    return (
        f'<geom name="ground" class="terrain" type="plane" pos="0 0 {_f([z])}" '
        f'size="{GROUND_SIZE_M:g} {GROUND_SIZE_M:g} 0.1"/>'
    )


def _box_geom(name: str, box: Box, rgba: str) -> str:
    pos = (*box.center_xy, box.base_z_m + box.size_xyz[2] / 2)
    quat = (math.cos(box.yaw_rad / 2), 0.0, 0.0, math.sin(box.yaw_rad / 2))
    return (
        f'<geom name="{name}" class="terrain" type="box" pos="{_f(pos)}" '
        f'size="{_f(np.asarray(box.size_xyz) / 2)}" quat="{_f(quat)}" rgba="{rgba}"/>'
    )


def _mjcf(geoms: list[str]) -> str:
    return "\n".join(geoms) + "\n"
