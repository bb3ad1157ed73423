<?xml version="1.0"?>
<!-- HEBI Daisy gains: HEBI's own Daisy kit's (kits/daisy/resources/gains18.xml of
     hebi-cpp-examples and hebi-python-examples), strategy 4 on all 18 modules, in module order
     L1_J1_base .. L6_J3_elbow; per leg base / shoulder / elbow. The one gains source of the robot,
     the rehearsal and the simulator (sim/servo.py runs these loops).
     One departure: the effort loop's target limits are the modules' peak torques, +-20 / 38 / 20
     N m (hebi_description: X8-9 20, X8-16 38), not the kit's +-10 / 20 / 10. The paper's stance
     and stairs need more than the kit's: on a tripod at the gait's first pose a shoulder carries
     23.5 N m of the kit's assumed 21 kg (statics), and on the stairs a back elbow was asked for
     24 N m with the body pitched 16 deg (the simulated stairs, seed 0, open loop). With the
     kit's limits the simulated walk sagged 0.4-0.5 rad on flat ground and a back elbow buckled on
     the stairs (the tracking watchdog stopped both). Put the kit's back to run its values exactly.
-->
<group_gains>
  <control_strategy>4 4 4 4 4 4 4 4 4 4 4 4 4 4 4 4 4 4</control_strategy>
  <position>
    <kp>15 30 15 15 30 15 15 30 15 15 30 15 15 30 15 15 30 15</kp>
    <ki>0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</ki>
    <kd>0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</kd>
    <feed_forward>0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</feed_forward>
    <min_target>-50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24 -50.24</min_target>
    <max_target>50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24 50.24</max_target>
    <min_output>-10 -20 -10 -10 -20 -10 -10 -20 -10 -10 -20 -10 -10 -20 -10 -10 -20 -10</min_output>
    <max_output>10 20 10 10 20 10 10 20 10 10 20 10 10 20 10 10 20 10</max_output>
    <output_lowpass>1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1</output_lowpass>
    <d_on_error>true true true true true true true true true true true true true true true true true true</d_on_error>
  </position>
  <velocity>
    <kp>0.05 0.1 0.05 0.05 0.1 0.05 0.05 0.1 0.05 0.05 0.1 0.05 0.05 0.1 0.05 0.05 0.1 0.05</kp>
    <ki>0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</ki>
    <kd>0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</kd>
    <feed_forward>1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1</feed_forward>
    <min_target>-10 -20 -10 -10 -20 -10 -10 -20 -10 -10 -20 -10 -10 -20 -10 -10 -20 -10</min_target>
    <max_target>10 20 10 10 20 10 10 20 10 10 20 10 10 20 10 10 20 10</max_target>
    <min_output>-1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1</min_output>
    <max_output>1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1</max_output>
    <output_lowpass>0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75 0.75</output_lowpass>
    <d_on_error>true true true true true true true true true true true true true true true true true true</d_on_error>
  </velocity>
  <effort>
    <kp>0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1 0.1</kp>
    <ki>0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0 0</ki>
    <kd>0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001 0.0001</kd>
    <feed_forward>1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1</feed_forward>
    <min_target>-20 -38 -20 -20 -38 -20 -20 -38 -20 -20 -38 -20 -20 -38 -20 -20 -38 -20</min_target>
    <max_target>20 38 20 20 38 20 20 38 20 20 38 20 20 38 20 20 38 20</max_target>
    <min_output>-1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1 -1</min_output>
    <max_output>1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1</max_output>
    <output_lowpass>0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5 0.5</output_lowpass>
    <d_on_error>false false false false false false false false false false false false false false false false false false</d_on_error>
  </effort>
</group_gains>
