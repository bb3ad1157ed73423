# The paper's box field (obstacles.yaml, copied unchanged below but for the name and the
# route) walked with turns: left 14 deg, right 28 deg, left 14 deg (0.04 rad/s, forward as fast
# as each turn leaves), so the feet cross the boxes at other angles than straight ahead, with
# the foothold and body pose corrections on throughout.
robot: daisy.yaml

scenario:
  name: obstacles_route
  terrain:
    kind: boxes
    course_length_m: 2.0
    box_size_m: [0.16, 0.095, 0.08]
    area_m: [2.0, 1.6]
    boxes_per_m2: 3.0

rates:
  base_rate_hz: 50
  foothold_rate_hz: 10
  map_rate_hz: 2

cpg:
  gait: tripod
  stride_m: 0.13

controller:
  field: height          # potential field from cell heights (Section V)
  danger_threshold_m: 0.03 # above the ground (Section V); eta and zeta: Table I's
  # Eq. 9 moves a foothold only while it is within this distance (m) of a box cell (the foot
  # radius and the touchdown's scatter, as safe_clearance_m): the Gaussians' tails otherwise
  # move clear footholds too, for no fewer failed footholds and higher impact peaks (measured,
  # seeds 101-120 and 201-220: peak 11.3 m/s^2 without, 9.7 with; open loop 9.7).
  descent_clearance_m: 0.06

sim:
  # The robot is put down as an operator would: within 5 cm and 3 degrees of the mark, drawn
  # from the run's seed, so seeds differ for the open loop too (it ignores the noisy sensors).
  start_jitter_m: 0.05
  start_jitter_yaw_deg: 3.0

teleop:
  source: scripted
  route:
    - {at_s: 0}                          # stand up (8 s), then walk straight
    - {at_s: 14, turn_rad_s: 0.04}       # 6 s: 14 deg to the left
    - {at_s: 20}
    - {at_s: 26, turn_rad_s: -0.04}      # 12 s: 28 deg to the right
    - {at_s: 38}
    - {at_s: 44, turn_rad_s: 0.04}       # 6 s: back to the start's heading
    - {at_s: 50}
