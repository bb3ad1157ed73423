"""MJCF of Daisy generated from the robot file: one source of truth with the controller.

The model is built at start from `configs/daisy.yaml` (the same geometry `kinematics.py` uses),
never committed, so the simulator cannot drift from the controller's kinematics;
`tools/export_mjcf.py` writes it out to look at. Conventions follow MuJoCo Menagerie: a robot
file (`daisy.xml`) with default classes (`daisy`, `visual` in group 2, `collision` in group 3,
`foot`), a `home` keyframe, and a scene file that includes the robot and adds light, ground and
terrain (`terrain` class).

Kinematic chain per leg, as HEBI's robot_model builds it (tests/test_sim_model.py checks that
MuJoCo's foot positions equal `kinematics.forward_kinematics`): a base frame at the mount angle
gamma_i; joint 1 about +z; joint 2 `shoulder_height_m` up, about +y on left legs (left-inside
bracket) and -y on right legs; upper link L2 along x; joint 3 about -y (left) / +y (right); lower
link L3 to the foot sphere, `foot_forward_offset_m` ahead of the leg plane. Joint names are the
HEBI module names, so actuator order is module order.

Masses: HEBI's element masses (the robot file's `masses`), placed at the actuators and link
midpoints; inertias from the geoms. Servos: `motor` actuators driven by HEBI's strategy 4
(`sim/servo.py`), force-limited to the modules' peak torques. Keyframes: `home` (standing
mid-stroke) and `rest` (the robot file's rest pose, sitting on the ground: every run starts
there).
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.config import Robot, Scenario
from daisy_runtime.core.kinematics import actuator_from_paper, elbow_ik, forward_kinematics
from daisy_runtime.core.locomotion import nominal_parameters
from daisy_runtime.core.robot_model import leg_geometry

ROBOT_FILE = "daisy.xml"
BASE_BODY = "base"
CAMERA = "d435i"
IMU_SITE = "imu"
STAND = "stand"  # the weld that holds the chassis in the air for one-leg tests
STAND_HEIGHT_M = 0.5  # the chassis' height on the stand: every foot hangs clear
REST_KEY = "rest"  # the keyframe every run starts from: the robot sitting on the ground


def _f(values) -> str:
    return " ".join(f"{float(v):.10g}" for v in np.atleast_1d(values))


def home_pose(scenario: Scenario) -> tuple[np.ndarray, float]:
    """The `home` keyframe: HEBI angles (6, 3) of the stance mid-stroke (theta1 = c_x,
    theta2 = c_y) and the body height (m) at which the lowest foot touches flat ground."""
    geom = leg_geometry(scenario.robot)
    p = nominal_parameters(scenario.robot, scenario.cpg)
    theta3 = elbow_ik(geom, p.c_x, p.c_y, np.asarray(scenario.cpg.track_y_m)).theta3
    theta = np.stack([p.c_x, p.c_y, theta3], axis=1)
    feet = forward_kinematics(geom, theta)
    height = float(-feet[:, 2].min() + scenario.robot.geometry.foot_radius_m)
    return actuator_from_paper(geom, theta), height


def robot_mjcf(robot: Robot, home_q: np.ndarray, home_height_m: float, sim_friction: float) -> str:
    """The robot file, daisy.xml."""
    g = robot.geometry
    geom = leg_geometry(robot)
    m = robot.masses
    lim = robot.joint_limits
    dyn = robot.joint_dynamics
    hebi = robot.hebi
    names = np.asarray(hebi.module_names).reshape(6, 3)
    seg = m.leg_segments_kg
    cam = robot.sensors.depth_camera
    pitch = cam.pitch_down_rad
    # MuJoCo cameras look along -z with +y up: x_cam = -y_body, y_cam = z_body pitched forward.
    cam_axes = _f([0, -1, 0, np.sin(pitch), 0, np.cos(pitch)])
    legs = []
    for i in range(6):
        side = geom.side[i]
        bx, by = geom.base_xy_m[i]
        gamma = geom.mount_angle_rad[i]
        n1, n2, n3 = names[i]
        axis2 = "0 1 0" if side > 0 else "0 -1 0"
        axis3 = "0 -1 0" if side > 0 else "0 1 0"
        foot_y = -side * g.foot_forward_offset_m
        legs.append(f"""
      <body name="L{i + 1}_hip" pos="{_f([bx, by, g.mount_height_m])}" euler="0 0 {gamma:.9f}">
        <joint name="{n1}" class="base"/>
        <geom class="visual" type="cylinder" size="0.045 0.04" pos="0 0 0.02" mass="{seg[0]:.10g}"/>
        <body name="L{i + 1}_thigh" pos="0 0 {g.shoulder_height_m:.10g}">
          <joint name="{n2}" class="shoulder" axis="{axis2}"/>
          <geom class="visual" type="cylinder" size="0.045 0.04" euler="1.5708 0 0"
                mass="{0.5 * seg[1]:.10g}"/>
          <geom class="visual" type="capsule" fromto="0 0 0 {g.upper_link_m:.10g} 0 0"
                size="0.02" mass="{0.5 * seg[1]:.10g}"/>
          <body name="L{i + 1}_shin" pos="{g.upper_link_m:.10g} 0 0">
            <joint name="{n3}" class="elbow" axis="{axis3}"/>
            <geom class="visual" type="cylinder" size="0.045 0.04" euler="1.5708 0 0"
                  mass="{0.5 * seg[2]:.10g}"/>
            <geom class="visual" type="capsule" fromto="0 0 0 {g.lower_link_m:.10g} {foot_y:.10g} 0"
                  size="0.02" mass="{0.5 * seg[2]:.10g}"/>
            <geom class="collision" type="capsule" size="0.02" fromto="0.05 {0.15 * foot_y:.10g}
                  0 {g.lower_link_m - 0.06:.10g} {foot_y:.10g} 0"/>
            <geom name="L{i + 1}_foot" class="foot" pos="{g.lower_link_m:.10g} {foot_y:.10g} 0"/>
            <site name="L{i + 1}_foot" pos="{g.lower_link_m:.10g} {foot_y:.10g} 0"
                  size="{g.foot_radius_m + 0.005:.10g}"/>
          </body>
        </body>
      </body>""")
    joints = [
        (kind, lim.position_min_rad[j], lim.position_max_rad[j], dyn, j)
        for j, kind in enumerate(("base", "shoulder", "elbow"))
    ]
    joint_defaults = "\n".join(
        f"""      <default class="{kind}">
        <joint range="{lo:.10g} {hi:.10g}" damping="{d.damping_nm_s[j]:.10g}"
               frictionloss="{d.friction_nm[j]:.10g}" armature="{d.armature_kgm2[j]:.10g}"/>
        <motor ctrlrange="{-lim.effort_max_nm[j]:.10g} {lim.effort_max_nm[j]:.10g}"/>
      </default>"""
        for kind, lo, hi, d, j in joints
    )
    classes = ("base", "shoulder", "elbow")
    motors = "\n".join(
        f'    <motor name="{names[i, j]}" joint="{names[i, j]}" class="{classes[j]}"/>'
        for i in range(6)
        for j in range(3)
    )
    home_qpos = _f([0, 0, home_height_m, 1, 0, 0, 0, *home_q.reshape(-1)])
    # `rest`: the robot file's rest pose, the chassis just above the ground (it settles onto it)
    rest_height = m.body_size_m[2] / 2 - m.body_com_m[2] + 0.002
    rest_qpos = _f([0, 0, rest_height, 1, 0, 0, 0, *robot.rest_q()])
    # Contact detection for scoring: touch sensors sum the normal force inside each site.
    touch_sensors = "\n".join(
        [f'    <touch name="L{i + 1}_touch" site="L{i + 1}_foot"/>' for i in range(6)]
        + ['    <touch name="chassis_touch" site="chassis"/>']
    )
    bs = np.asarray(m.body_size_m) / 2
    return f"""<mujoco model="daisy">
  <compiler angle="radian" autolimits="true" inertiafromgeom="true"/>
  <option timestep="0.002" integrator="implicitfast"/>
  <default>
    <default class="daisy">
      <joint type="hinge" limited="true"/>
      <geom contype="0" conaffinity="0"/>
      <site group="4"/>
{joint_defaults}
      <default class="visual">
        <geom group="2" density="0" rgba="0.75 0.1 0.1 1"/>
      </default>
      <default class="collision">
        <geom group="3" contype="0" conaffinity="1" condim="3" density="0"
              rgba="0.4 0.4 0.4 0.3"/>
      </default>
      <default class="foot">
        <geom type="sphere" size="{g.foot_radius_m:.10g}" group="3" contype="0" conaffinity="1"
              condim="3" friction="{sim_friction:.10g} 0.005 0.0001" density="0"
              rgba="0.1 0.1 0.1 1"/>
      </default>
    </default>
  </default>
  <worldbody>
    <body name="{BASE_BODY}" childclass="daisy" pos="0 0 {home_height_m:.10g}">
      <freejoint name="root"/>
      <geom name="chassis" class="collision" type="box" size="{_f(bs)}"
            pos="{_f(m.body_com_m)}" mass="{m.body_kg:.10g}"/>
      <geom class="visual" type="box" size="{_f(bs * [1, 1, 0.9])}" pos="{_f(m.body_com_m)}"
            mass="0"/>
      <site name="{IMU_SITE}" pos="0 0 0"/>
      <site name="chassis" type="box" size="{_f(bs + 0.005)}" pos="{_f(m.body_com_m)}"/>
      <camera name="{CAMERA}" pos="{_f(cam.position_m)}" xyaxes="{cam_axes}"
              fovy="{cam.fov_deg[1]:.10g}"/>
      <geom class="visual" type="box" size="0.0125 0.045 0.0125" pos="{_f(cam.position_m)}"
            rgba="0.2 0.2 0.2 1"/>{"".join(legs)}
    </body>
  </worldbody>
  <equality>
    <!-- `--legs`: the chassis held on a stand, clear of the ground (off unless asked for) -->
    <weld name="{STAND}" body1="{BASE_BODY}" active="false"/>
  </equality>
  <actuator>
{motors}
  </actuator>
  <sensor>
    <framequat name="imu_quat" objtype="site" objname="{IMU_SITE}"/>
    <gyro name="imu_gyro" site="{IMU_SITE}"/>
    <accelerometer name="imu_acc" site="{IMU_SITE}"/>
{touch_sensors}
  </sensor>
  <keyframe>
    <key name="home" qpos="{home_qpos}"/>
    <key name="{REST_KEY}" qpos="{rest_qpos}"/>
  </keyframe>
</mujoco>
"""


def scene_mjcf(terrain_geoms: str, timestep_s: float) -> str:
    """The scene: includes daisy.xml, adds light, the terrain class and the terrain's geoms."""
    return f"""<mujoco model="daisy scene">
  <include file="{ROBOT_FILE}"/>
  <option timestep="{timestep_s:.10g}" integrator="implicitfast"/>
  <statistic center="0.5 0 0.3" extent="2.5"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="-25" offwidth="640" offheight="480"/>
  </visual>
  <asset>
    <texture type="2d" name="grid" builtin="checker" mark="edge" rgb1="0.3 0.4 0.5"
             rgb2="0.2 0.3 0.4" markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="grid" texture="grid" texuniform="true" texrepeat="5 5" reflectance="0.1"/>
  </asset>
  <default>
    <default class="terrain">
      <geom contype="1" conaffinity="0" condim="3" group="0" material="grid"
            friction="1 0.005 0.0001"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true"/>
{terrain_geoms}
  </worldbody>
</mujoco>
"""


def model_files(scenario: Scenario, terrain_geoms: str) -> dict[str, str]:
    """{'scene.xml': ..., 'daisy.xml': ...} for a scenario and its terrain's geoms."""
    home_q, height = home_pose(scenario)
    robot = robot_mjcf(scenario.robot, home_q, height, scenario.sim.foot_friction)
    return {
        "scene.xml": scene_mjcf(terrain_geoms, scenario.sim.timestep_s),
        ROBOT_FILE: robot,
    }


def build_model(scenario: Scenario, terrain_geoms: str):
    """A compiled mujoco.MjModel of Daisy on the given terrain geoms."""
    import mujoco

    files = model_files(scenario, terrain_geoms)
    return mujoco.MjModel.from_xml_string(
        files["scene.xml"], assets={ROBOT_FILE: files[ROBOT_FILE].encode()}
    )
