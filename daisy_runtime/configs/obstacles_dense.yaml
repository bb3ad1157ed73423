# A denser box field than obstacles.yaml's: a course beyond the paper's two, for checking its
# box-field claims (issue: "one denser box field"). Not the paper's course and not tuned on:
# the robot, rates, CPG and controller settings are those of obstacles.yaml (the paper's box
# field, Section V, Table II), copied unchanged; only boxes_per_m2 differs. The paper's boxes,
# 16 x 9.5 x 8 cm, placed at random from the run's seed; every cell more than 0.03 m above the
# ground is dangerous.
robot: daisy.yaml

scenario:
  name: obstacles_dense
  terrain:
    kind: boxes
    course_length_m: 2.0          # as obstacles.yaml
    box_size_m: [0.16, 0.095, 0.08] # the paper's box (Section V)
    area_m: [2.0, 1.6]            # as obstacles.yaml
    # 1.5 times obstacles.yaml's 3.0: 14 boxes instead of 10 on the 2.0 x 1.6 m area, 6.8 % of
    # it covered (13.5 % with the foot radius around each box, which is dangerous too)
    boxes_per_m2: 4.5

rates:                            # as obstacles.yaml
  base_rate_hz: 50
  foothold_rate_hz: 10
  map_rate_hz: 2

cpg:                              # as obstacles.yaml
  gait: tripod
  stride_m: 0.13

controller:                       # as obstacles.yaml (the reasons and measurements are there)
  field: height                   # potential field from cell heights (Section V)
  danger_threshold_m: 0.03        # above the ground (Section V); eta and zeta: Table I's
  descent_clearance_m: 0.06       # Eq. 9 moves a foothold only within this of a box cell

sim:                              # as obstacles.yaml: put down within 5 cm and 3 deg
  start_jitter_m: 0.05
  start_jitter_yaw_deg: 3.0
