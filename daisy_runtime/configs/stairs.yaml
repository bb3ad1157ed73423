# The paper's stairs (Section V, Table III): 5 irregular steps, 14.5, 14.5, 14.5, 16 and 16 cm,
# treads of 35 to 52 cm, then the top platform. Average slopes about 17 deg over the first three
# steps and 26 deg over the last two (these treads give 17.0 and 24.6 deg as rise over tread:
# 26 deg would need treads below the paper's 35 cm minimum). Cells where the map's gradient
# exceeds the paper's 0.03 (metres of height per cell, see `danger_threshold`) are dangerous.
robot: daisy.yaml

scenario:
  name: stairs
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
  # Eq. 6's threshold as a slope (m/m). The paper's 0.03 is a height change per map cell: its
  # gradient map is taken over the grid's indices (the released implementation calls
  # np.gradient on the elevation matrix without a spacing), so at 0.05 m cells it is a slope
  # of 0.03 / 0.05 = 0.6. Read as 0.03 m/m (1.5 mm per cell) it sits far below the map's noise
  # (sigma 8-15 mm per cell on the treads here: central differences scatter by ~0.1-0.2) and
  # marked 12-21 % of the tread cells more than 10 cm from an edge as dangerous (seed 7, 8-28 s),
  # a plateau of P with no descent direction; 0.6 marks none of them, only the risers and the
  # cells beside them (a 14.5 cm riser gives 1.45).
  danger_threshold: 0.6
  eta_m2: 0.05           # Eq. 7 (Table I)
  # Eq. 9 moves a foothold only while it is within this distance (m) of a dangerous cell: the
  # foot radius and the touchdown's scatter (the default safe_clearance_m). With Eq. 7's wide
  # Gaussians (sigma 0.19 m at a riser) the descent otherwise moves footholds anywhere on a
  # tread, a fifth to a third of the steps ending clamped at the 0.12 m bound, and the trials
  # that fail trip the tilt watchdog. Measured, adaptive, seeds 101-120 and 201-220: success
  # 77.5 % with 0.03 and no rule, 62.5 % with the threshold above alone, 87.5 % with the rule
  # alone, 97.5 % with both (the rule at 0.04 m: 97.5 %, at 0.10 m: 85 %).
  descent_clearance_m: 0.06
  # No local-optimum fallback here. Measured with the threshold read as 0.03 m/m, which marked
  # scattered tread cells: few footholds had 6 cm of clearance and the fallback replaced the
  # paper's descent on about half the swings (5 of seeds 1-10 reached the top with it, 8
  # without); not measured again with the threshold above.
  safe_clearance_m: 0.0
  attitude:
    # Level, not parallel to the stairs (`map_slope`): a body pitched with the slope carries its
    # CoM, 0.3 m above the feet, about 0.12 m downhill at 24 degrees, out of the tripod that
    # lands after the hind legs stepped back from a riser, and tips backward. Measured, seeds
    # 1-10: 10 reach the top level, 8 with map_slope (seeds 1-20 level: 18).
    pitch_target: level

sim:
  # The robot is put down as an operator would: within 5 cm and 3 degrees of the mark, drawn
  # from the run's seed, so seeds differ for the open loop too (it ignores the noisy sensors).
  start_jitter_m: 0.05
  start_jitter_yaw_deg: 3.0
