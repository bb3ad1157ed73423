# The paper's stairs (stairs.yaml, copied unchanged below but for the name, the start heading
# and the route) with a route an operator would drive: put down 20 deg to the left of the
# flight, walk 6 s at that angle, turn right 20 deg (at 0.04 rad/s, forward as fast as the turn
# leaves), then climb straight. The heading loop turns relative to the start's heading, which
# the seed's start jitter (+-3 deg, as stairs.yaml) leaves off the flight's axis as before.
robot: daisy.yaml

scenario:
  name: stairs_route
  terrain:
    kind: stairs
    run_up_m: 0.8
    step_heights_m: [0.145, 0.145, 0.145, 0.16, 0.16]
    tread_depths_m: [0.52, 0.45, 0.45, 0.35, 0.35]
    platform_m: 1.2

rates:
  base_rate_hz: 50
  foothold_rate_hz: 10
  map_rate_hz: 2

cpg:
  gait: tripod
  stride_m: 0.13
  step_height_rad: 0.8   # b: lifts the foot about 0.23 m, clear of a 16 cm step

controller:
  field: gradient        # potential field from the map's gradient (Eq. 6-7)
  # Eq. 6's 0.03 (Section V) as the paper's code reads it: metres of height change per map
  # cell (np.gradient over the grid's indices), a slope of 0.6 at 0.05 m cells; as 0.03 m/m it
  # would sit below the map's noise on the treads. eta and zeta: Table I's, per cell too.
  danger_threshold_m: 0.03
  # Eq. 9 moves a foothold only while it is within this distance (m) of a dangerous cell: the
  # foot radius and the touchdown's scatter (the default safe_clearance_m). With Eq. 7's wide
  # Gaussians (sigma 0.19 m at a riser) the descent otherwise moves footholds anywhere on a
  # tread, a fifth to a third of the steps ending clamped at the 0.12 m bound, and the trials
  # that fail trip the tilt watchdog. Measured, adaptive, seeds 101-120 and 201-220: success
  # 77.5 % with 0.03 and no rule, 62.5 % with the threshold above alone, 87.5 % with the rule
  # alone, 97.5 % with both (the rule at 0.04 m: 97.5 %, at 0.10 m: 85 %). Measured with Eq. 7
  # read in metres; with the per-cell reading (sigma 0.04 m at a riser) not measured again.
  descent_clearance_m: 0.06
  # No local-optimum fallback here. Measured with the threshold read as 0.03 m/m, which marked
  # scattered tread cells: few footholds had 6 cm of clearance and the fallback replaced the
  # paper's descent on about half the swings (5 of seeds 1-10 reached the top with it, 8
  # without); not measured again with the threshold above.
  safe_clearance_m: 0.0
  # The open loop (the paper's baseline, Section V): no foothold correction and the body-pose
  # correction "fixed to match the stairs' average slope", here 19.6 degrees nose up (rise over
  # run of the whole flight), from the first riser on, level before. The adaptive controller
  # ignores it and keeps `attitude.pitch_target` below.
  fixed_pitch_deg: terrain
  attitude:
    # Level, not parallel to the stairs (`map_slope`): a body pitched with the slope carries its
    # CoM, 0.3 m above the feet, about 0.12 m downhill at 24 degrees, out of the tripod that
    # lands after the hind legs stepped back from a riser, and tips backward. Measured, seeds
    # 1-10: 10 reach the top level, 8 with map_slope (seeds 1-20 level: 18).
    pitch_target: level

sim:
  start_yaw_deg: 20
  # The robot is put down as an operator would: within 5 cm and 3 degrees of the mark, drawn
  # from the run's seed, so seeds differ for the open loop too (its only sensors are the IMU and
  # the pose estimate its fixed pitch reads).
  start_jitter_m: 0.05
  start_jitter_yaw_deg: 3.0

teleop:
  source: scripted
  route:
    - {at_s: 0}                          # stand up (8 s), then walk at the start's heading
    - {at_s: 14, turn_rad_s: -0.04}      # 8.73 s: 20 deg to the right, facing the flight
    - {at_s: 22.73}                      # straight on, up the stairs
