# A mixed irregular flight of our own design: a course beyond the paper's two, for checking its
# stairs claims on other risers and treads (issue: "two more flights of your own design").
# Not the paper's course and not tuned on: the robot, rates, CPG and controller settings are
# those of stairs.yaml (the paper's stairs, Table III), copied unchanged. 5 steps whose risers
# go down as well as up (10 to 15 cm, none of the paper's 14.5 or 16) on treads of 40 to 60 cm
# (longer than the paper's longest, 52 cm, and shorter), then the top platform. The simulator
# names the two parts "17deg" and "26deg" after the paper's: here they are the first three
# steps (rise over tread 13.4 deg) and the last two (13.6 deg).
robot: daisy.yaml

scenario:
  name: stairs_mixed
  terrain:
    kind: stairs
    run_up_m: 0.8           # as stairs.yaml: the first riser 0.1 m beyond the 0.7 m start disc
    # low and high risers in no order, so no riser predicts the next; the highest is below the
    # paper's 16 cm, which the robot climbs (stairs.yaml)
    step_heights_m: [0.10, 0.15, 0.12, 0.10, 0.15]
    # long and short treads in no order: where the footholds fall against the edges changes
    # from step to step for the open loop's fixed 0.26 m steps
    tread_depths_m: [0.60, 0.40, 0.55, 0.45, 0.58]
    platform_m: 1.2         # as stairs.yaml: the goal lies 0.35 m onto it

rates:                      # as stairs.yaml
  base_rate_hz: 50
  foothold_rate_hz: 10
  map_rate_hz: 2

cpg:                        # as stairs.yaml
  gait: tripod
  stride_m: 0.13
  step_height_rad: 0.8      # b: lifts the foot about 0.23 m, clear of a 15 cm step

controller:                 # as stairs.yaml (the reasons and measurements are there)
  field: gradient           # potential field from the map's gradient (Eq. 6-7)
  danger_threshold_m: 0.03  # Eq. 6's 0.03, metres of height change per map cell
  descent_clearance_m: 0.06 # Eq. 9 moves a foothold only within this of a dangerous cell
  safe_clearance_m: 0.0     # no local-optimum fallback
  fixed_pitch_deg: terrain  # open loop: pitch fixed to the flight's average slope (Section V)
  attitude:
    pitch_target: level     # a body pitched with the slope tips backward (stairs.yaml)

sim:                        # as stairs.yaml: put down within 5 cm and 3 deg, from the seed
  start_jitter_m: 0.05
  start_jitter_yaw_deg: 3.0
