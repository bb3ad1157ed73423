"""The simulated body's, actuators' and contacts' realism with `sim.physics: realistic` (the
schema of `sim.body_model`); every value cites its source or gives its working.

Sources: **FORUM** forums.hebi.us t=16 (HEBI on the X-series' series springs); **DESC**
HebiRobotics/hebi_description `actuator.xacro`; **MENAGERIE** google-deepmind/mujoco_menagerie
(`unitree_a1`, `unitree_go2`, `anybotics_anymal_c`); the facts file is
/work/shared/robot/sensor-actuator-facts.md. **E** = an estimate, its working beside it.

Per-seed draws (mass, centre of mass, friction, spring stiffness, latency jitter) are the
simulator's ground truth; no controller code sees them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from pydantic import Field, model_validator

from daisy_runtime.config.robot import Model, _n_tuple

if TYPE_CHECKING:  # what the validated fields hold; pydantic sees the constrained forms
    Range = tuple[float, float]
    Solref = tuple[float, float]
    Solimp = tuple[float, float, float]
else:
    Range = _n_tuple(float, 2, ge=0, le=1e5)
    Solref = _n_tuple(float, 2, gt=0, le=10)
    Solimp = _n_tuple(float, 3, ge=0, le=1)


class BodyRealism(Model):
    """The X-series series springs, the feet's compliance, and what differs from robot to
    robot and run to run (mass, centre of mass, friction, latency)."""

    # The X-series output is a spring in series with the gearbox; effort is sensed from its
    # deflection and position after it (facts file, section 1). Units after early 2019 are
    # nonlinear: about 30-70 N m/rad near zero load, 300-1000 N m/rad at full load, calibrated
    # per unit (FORUM). Each module's stiffness at zero and at full load is drawn per seed
    # uniformly in these ranges, and rises linearly with |torque| up to the module's peak torque
    # (E: the forum gives the two ends only).
    spring_stiffness_low_nm_rad: Range = (30.0, 70.0)
    spring_stiffness_full_nm_rad: Range = (300.0, 1000.0)
    # The gearbox's reflected rotor inertia sits before the spring: the robot file's
    # `joint_dynamics.armature_kgm2` moves to the motor side. The output keeps this fraction of
    # it (E: the output stage's own bearing and housing, no figure published; enough to keep the
    # spring's coupling stable at the 5 ms physics step, tests/test_sim_body.py checks it).
    output_armature_fraction: float = Field(default=0.2, ge=0, le=1)
    # Foot compliance: the Menagerie's legged robots all give their feet solimp 0.015 1 0.031
    # with the default solref 0.02 1 (MENAGERIE; facts file, section 5: 5.1 mm resting
    # penetration, about 13 kN/m for Daisy's 7 kg a foot). No rubber-foot figure is published.
    foot_solref: Solref = (0.02, 1.0)
    foot_solimp: Solimp = (0.015, 1.0, 0.031)
    # Foot-ground friction, drawn per seed uniformly in this range (the 0.6-1.0: rubber
    # on wood, concrete and painted steps; the Menagerie's feet use 0.8, inside it)
    friction: Range = (0.6, 1.0)
    # The chassis' mass is scaled by a factor drawn per seed within +-this fraction, and its
    # centre of mass moved in x and y by up to this fraction of the chassis' half-length and
    # half-width (E: a payload, battery or computer placed differently; the 10 %)
    mass_fraction: float = Field(default=0.10, ge=0, le=0.5)
    com_fraction: float = Field(default=0.10, ge=0, le=0.5)
    # Each command and feedback sample is late by up to this much more than `sim.*_latency_s`
    # (uniform, s), never overtaking an earlier one. No HEBI figure is published; E: a bare
    # thread that sleeps to deadlines on a shared Linux computer is late by 0.3-2 ms at p99
    # (daisy-bench's lateness baseline on this machine), so 2 ms.
    latency_jitter_s: float = Field(default=0.002, ge=0, le=0.1)

    @model_validator(mode="after")
    def _ranges(self) -> BodyRealism:
        for key in ("spring_stiffness_low_nm_rad", "spring_stiffness_full_nm_rad", "friction"):
            lo, hi = getattr(self, key)
            if lo > hi:
                raise ValueError(f"{key}: the lower bound {lo} exceeds the upper {hi}")
        if self.spring_stiffness_low_nm_rad[0] <= 0 or self.friction[0] <= 0:
            raise ValueError("spring stiffness and friction must be > 0")
        return self
