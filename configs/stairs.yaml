# The paper's stairs (Section V, Table III): 5 irregular steps, 14.5, 14.5, 14.5, 16 and 16 cm,
# treads of 35 to 52 cm, then the top platform. Average slopes about 17 deg over the first three
# steps and 26 deg over the last two (these treads give 17.0 and 24.6 deg as rise over tread:
# 26 deg would need treads below the paper's 35 cm minimum). Cells where the map's gradient
# exceeds 0.03 are dangerous.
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
  danger_threshold: 0.03
  eta_m2: 0.05           # Eq. 7 (Table I)
  # No local-optimum fallback here: on a noisy depth map the gradient threshold marks scattered
  # tread cells, so few footholds have 6 cm of clearance and the fallback would replace the
  # paper's descent on about half the swings (measured: 5 of seeds 1-10 reach the top with it,
  # 8 without).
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
