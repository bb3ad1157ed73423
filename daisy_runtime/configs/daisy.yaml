# HEBI Daisy hexapod: the robot file. Every number is a fact about the robot
# (../shared/robot/daisy-facts.md); scenario files name this file with `robot: daisy.yaml`.
# Legs in the paper's order: 1 left front, 2 right front, 3 left middle, 4 right middle,
# 5 left back, 6 right back. Body frame: x forward, y left, z up.
name: daisy

geometry:
  # Leg bases about body z from x, and their distance from the body origin
  # (the authors' kinematics and HEBI's Daisy kit agree).
  mount_angle_deg: [30, -30, 90, -90, 150, -150]
  mount_radius_m: [0.2375, 0.2375, 0.1875, 0.1875, 0.2375, 0.2375]
  mount_height_m: 0.0
  # From HEBI's robot_model of the leg (X8-9, X5-HeavyBracket, X8-16, X5 0.325 m twist pi,
  # X8-9, X5 0.325 m): joint-2 axis 0.1001 m above the leg base, foot 0.0625 m ahead of the
  # leg's vertical plane; both links 0.325 m (paper Table I; the authors' URDF has 0.3195 m).
  shoulder_height_m: 0.1001
  foot_forward_offset_m: 0.0625
  upper_link_m: 0.325
  lower_link_m: 0.325
  foot_radius_m: 0.025

joint_limits:
  # HEBI module angles, [base, shoulder, elbow] of every leg (the authors' URDF).
  position_min_rad: [-1.5708, -1.5708, -3.1415]
  position_max_rad: [1.5708, 1.5708, 3.1415]
  # At most the modules' no-load speeds (hebi.no_load_speed_rad_s, where the motor line's torque
  # is zero; the config refuses more): the X8-16 shoulder's 1.571 rad/s (hebi_description's
  # limit); the X8-9 joints keep the authors' URDF's 2.209 rad/s, under their 3.142.
  velocity_max_rad_s: [2.209, 1.571, 2.209]
  # HEBI peak torques of X8-9, X8-16, X8-9 (the URDF says 30 N m for all three).
  effort_max_nm: [20.0, 38.0, 20.0]

# The pose Daisy sits in, chassis on the ground (HEBI angles, rad; per leg base, shoulder,
# elbow): the feet at their stroke centres, their centres 1 cm above the body origin, so they
# hang about 1 cm clear of the ground under the chassis (its bottom is 2.3 cm below the
# origin). `--sim` and `--rehearse` start from it; the stand-up lifts the body from it, the
# sit-down returns to it, and the zeroing check compares the modules against it.
rest_pose_rad:
  - [0.36, -0.64, -1.72]
  - [-0.36, 0.64, 1.72]
  - [0.02, -0.76, -2.05]
  - [-0.02, 0.76, 2.05]
  - [0.04, -0.76, -2.07]
  - [-0.04, 0.76, 2.07]

joint_dynamics:
  damping_nm_s: [0.1, 0.1, 0.1]   # the authors' URDF
  friction_nm: [0.2, 0.2, 0.2]    # the authors' URDF
  # Not in the sources: geared rotor inertia, about (rotor inertia) x (gear ratio)^2.
  armature_kgm2: [0.05, 0.12, 0.05]

hebi:
  family: Daisy
  module_names: [
    L1_J1_base, L1_J2_shoulder, L1_J3_elbow,
    L2_J1_base, L2_J2_shoulder, L2_J3_elbow,
    L3_J1_base, L3_J2_shoulder, L3_J3_elbow,
    L4_J1_base, L4_J2_shoulder, L4_J3_elbow,
    L5_J1_base, L5_J2_shoulder, L5_J3_elbow,
    L6_J1_base, L6_J2_shoulder, L6_J3_elbow,
  ]
  actuator_types: [X8-9, X8-16, X8-9]
  bracket_type: X5-HeavyBracket
  link_type: X5
  # Every loop's gains: HEBI's Daisy kit's (strategy 4; position kp 15 / 30 / 15, kd 0,
  # output +-10 / 20 / 10 N m, velocity and effort loops), but the effort loop may aim for the
  # modules' peak torques, not the kit's 10 / 20 / 10: the paper's stance needs more (the file
  # says why).
  gains_file: gains/daisy_gains.xml  # sent with acknowledgement before anything moves
  # The simulated servos' motor line (sim/servo.py), estimates: stall torque = HEBI's peak
  # torques (hebi_description actuator.xacro effort limits: X8-9 20 N m, X8-16 38 N m), no-load
  # speed = its velocity limits (3.142 and 1.571 rad/s). HEBI's chart says both ends cannot be
  # reached together; no torque-speed curve is published (sensor-actuator-facts.md, section 1).
  stall_torque_nm: [20.0, 38.0, 20.0]
  no_load_speed_rad_s: [3.142, 1.571, 3.142]
  # `--legs`: a leg in the air needs about 1 / 5 / 4 N m (its own weight at full reach); the cap
  # leaves a margin and no more, on the modules themselves.
  torque_cap_nm: [3.0, 8.0, 6.0]
  # The modules stop by themselves when no command arrives for this long (the runtime died).
  command_lifetime_s: 0.1
  feedback_rate_hz: 200.0  # HEBI's Daisy kit (C++ and Python): 200 Hz feedback and commands
  lookup_timeout_s: 5.0

masses:
  # Source chosen: HEBI (its robot_model and kit), not the authors' URDF (29.8 kg, which counts
  # brackets, cables and batteries differently). Leg segments from robot_model's element masses:
  # hip = X8-9 0.48 + bracket 0.215, thigh = X8-16 0.5 + link 0.329, shin = X8-9 0.48 + link
  # 0.329 (2.333 kg a leg). Chassis = the kit's assumed 21 kg minus the six legs.
  body_kg: 7.0
  body_com_m: [-0.0028, -0.0003, 0.0271]  # the authors' URDF
  body_size_m: [0.46, 0.36, 0.10]
  leg_segments_kg: [0.695, 0.829, 0.809]

sensors:
  # Leg odometry (joints, feet on the ground, IMU): needs no tracking camera. `t265` takes the
  # T265's pose, which only pyrealsense2 2.53.1 on Python <= 3.10 can drive (docs/robot.md).
  odometry: legs
  depth_camera:
    model: D435i
    # The authors' URDF: 0.1 m ahead of and 0.3 m above the body origin, pitched down 0.2 rad.
    position_m: [0.1, 0.0, 0.3]
    pitch_down_rad: 0.2
    range_min_m: 0.3
    range_max_m: 3.0
    fov_deg: [87.0, 58.0]
    # z^2 s / (f B) at 1 m: subpixel s = 0.08 px (Intel's depth tuning guide), baseline
    # B = 49.9 mm and f = 209.1 px at 424 x 240 (librealsense's D435i unit dump), the stream
    # below (decimation after it is not counted: a bound, not a fit)
    noise_at_1m_m: 0.0077
  tracking_camera:
    model: T265
    # Not in the sources: assumed just below the D435i, looking ahead.
    position_m: [0.1, 0.0, 0.25]
    pitch_down_rad: 0.0
