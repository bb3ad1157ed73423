# Flat ground, straight ahead: the smallest scenario, and `daisy-run --sim`'s default.
robot: daisy.yaml

scenario:
  name: flat
  terrain:
    kind: flat
    course_length_m: 3.0

rates:
  base_rate_hz: 50     # CPG and joint commands
  foothold_rate_hz: 10 # foothold prediction and correction
  map_rate_hz: 2       # elevation map and potential field

cpg:
  gait: tripod
  stride_m: 0.13       # s (Table I)

controller:
  field: gradient
