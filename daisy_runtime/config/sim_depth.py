"""The simulated D435i's artefacts with `sim.sensors: realistic` (the schema of
`sim.depth_model`); every value cites its source (datasheet, librealsense, a measurement).

Sources: **LRS** IntelRealSense/librealsense
`unit-tests/dds/d435i.py` (a real unit's profile dump); **TUNE** Intel's "Tuning depth cameras
for best performance" (quoted by a third party, the primary not read). **Estimate**: no source
found; the working is given next to the value.

The noise and the minimum range are the stereo matching's of the robot file's depth stream
(`sensors.depth_camera.stream`, 424 px wide: f = 209 px), which the coarser simulated image
stands for, unless `stereo_width_px` names another width; the shadow widths are angles and use
the simulated image's own f.
"""

from __future__ import annotations

from pydantic import Field

from daisy_runtime.config.robot import Model


class DepthRealism(Model):
    """What the real depth stream has and the ray cast does not."""

    # Stereo baseline (m): the IR1 -> IR2 extrinsics of a real D435i (LRS d435i.py)
    baseline_m: float = Field(default=0.0499, gt=0, le=0.2)
    # Subpixel matching RMS (px) of sigma_z = z^2 * s / (f * B): "s ~ 0.08 px typical" (TUNE)
    subpixel_px: float = Field(default=0.08, ge=0, le=1)
    # Disparity search range (px): MinZ = f * B / 126 (TUNE); closer than MinZ there is no depth
    disparity_search_px: int = Field(default=126, ge=1, le=1024)
    # Z16 depth unit (m): 1 mm, the D435i's default (LRS d435i.py; adjustable 1e-6..0.01 m)
    depth_unit_m: float = Field(default=0.001, gt=0, le=0.01)
    # None: the noise and MinZ at the robot file's stream width; a width (px): at that stream
    # width's (f scales with the width)
    stereo_width_px: int | None = Field(default=None, ge=8, le=1280)
    # Flying pixels (no source found: estimate). A depth discontinuity is a step between
    # neighbouring pixels whose depth ratio exceeds 1 + flying_edge_jump beyond the steps on
    # either side (a plane's disparity is affine in the image, so a slanted floor has no
    # discontinuity): 0.1, about three times the depth noise at 1 m of the default 89 x 52
    # image (sigma 34 mm: 0.08 px / (46.9 px * 0.0499 m)), so that noise alone does not make
    # edges. The pixels on both sides of it, where the matcher's window straddles the near and
    # the far surface, each get with probability flying_fraction a depth between the two
    # (uniform in disparity): 0.5, an even chance for a window half on each surface.
    flying_edge_jump: float = Field(default=0.1, gt=0, le=10)
    flying_fraction: float = Field(default=0.5, ge=0, le=1)
    # Holes (no source found: estimate): this fraction of the valid pixels is lost in square
    # blobs of hole_blob_px x hole_blob_px pixels of the simulated image. 0.02: a guess at what
    # an indoor scene with the IR projector on loses to dark, shiny or textureless spots (no
    # figure was found); 2 px of the 89 px wide image is about 2 deg, roughly 10 x 10 px of the
    # 424 wide stream
    hole_fraction: float = Field(default=0.02, ge=0, lt=1)
    hole_blob_px: int = Field(default=2, ge=1, le=16)
    # The camera mount's calibration error (no source found: estimate), drawn per seed and
    # uniform in +- these: the simulator renders from the robot file's mount plus the offsets,
    # the controller keeps the robot file's mount. 3 mm per axis: a mount measured with a ruler
    # and calipers on the assembled robot; 0.5 deg pitch: two M3 screws about 45 mm apart (the
    # D435i's rear mounting holes, from memory of the drawing, not checked) with about 0.2 mm of
    # clearance each tilt it by up to 0.4 mm / 45 mm = 0.5 deg
    mount_position_tol_m: float = Field(default=0.003, ge=0, le=0.05)
    mount_pitch_tol_deg: float = Field(default=0.5, ge=0, le=10)
