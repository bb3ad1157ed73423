"""The simulated D435i's artefacts with `sim.sensors: realistic` (the schema of
`sim.depth_model`); every value cites its source (datasheet, librealsense, a measurement)."""

from __future__ import annotations

from daisy_runtime.config.robot import Model


class DepthRealism(Model):
    """What the real depth stream has and the ray cast does not."""
