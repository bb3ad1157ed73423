# A steeper flight than the paper's, of our own design: a course beyond the paper's two, for
# checking its stairs claims (issue: "treads shorter than 35 cm and risers of 16 cm or more").
# Not the paper's course and not tuned on: the robot, rates, CPG and controller settings are
# those of stairs.yaml (the paper's stairs, Table III), copied unchanged; only the tilt
# watchdog's limit differs (below). 5 irregular steps of
# 16 to 17 cm on treads of 30 to 33 cm, rise over tread 26.8 deg over the first three steps and
# 28.4 deg over the last two (the paper's: 17.0 and 24.6), then the top platform. The simulator
# names the two parts "17deg" and "26deg" after the paper's: here they are the first three
# steps and the last two.
robot: daisy.yaml

scenario:
  name: stairs_steep
  terrain:
    kind: stairs
    run_up_m: 0.8           # as stairs.yaml: the first riser 0.1 m beyond the 0.7 m start disc
    # every riser 16 cm or more, none above 17 cm: below the foot's lift of about 0.23 m
    # (cpg.step_height_rad); irregular, as the paper's
    step_heights_m: [0.16, 0.165, 0.16, 0.17, 0.165]
    # every tread under 35 cm, none below 30 cm: at least 0.15 m of each lies outside the
    # dangerous bands at its two edges (0.05 m plus the foot radius each); irregular, so the
    # open loop's fixed 0.26 m steps (2 x stride) fall differently against each tread's edges
    tread_depths_m: [0.33, 0.31, 0.32, 0.30, 0.32]
    platform_m: 1.2         # as stairs.yaml: the goal lies 0.35 m onto it

rates:                      # as stairs.yaml
  base_rate_hz: 50
  foothold_rate_hz: 10
  map_rate_hz: 2

cpg:                        # as stairs.yaml
  gait: tripod
  stride_m: 0.13
  step_height_rad: 0.8      # b: lifts the foot about 0.23 m, clear of a 17 cm step

controller:                 # as stairs.yaml (the reasons and measurements are there)
  field: gradient           # potential field from the map's gradient (Eq. 6-7)
  danger_threshold_m: 0.03  # Eq. 6's 0.03, metres of height change per map cell
  descent_clearance_m: 0.06 # Eq. 9 moves a foothold only within this of a dangerous cell
  safe_clearance_m: 0.0     # no local-optimum fallback
  fixed_pitch_deg: terrain  # open loop: pitch fixed to the flight's average slope (Section V)
  attitude:
    pitch_target: level     # a body pitched with the slope tips backward (stairs.yaml)

safety:
  # The flight rises at 27-28 deg, so the default 35 deg left 7 deg of sway before the tilt
  # watchdog stopped a climb that was not falling (report-1: 10 of 20 adaptive trials stopped
  # at 35.0-36.4 deg). 40 deg leaves 12 deg and still trips before the simulator judges a
  # fall (sim.fall_tilt_deg, 45). Checked on development seeds 1-10 only: adaptive 7 -> 9 of
  # 10 at the top (the same with 45), open loop 0 of 10 either way.
  tilt_limit_deg: 40

sim:                        # as stairs.yaml: put down within 5 cm and 3 deg, from the seed
  start_jitter_m: 0.05
  start_jitter_yaw_deg: 3.0
