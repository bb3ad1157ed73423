"""The planner's foothold corrections turned into CPG parameter targets (Section IV-C and
Eq. 10-11): per-swing offsets with their resets and latches, and the strokes in force."""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.cpg import (
    CpgParameters,
)
from daisy_runtime.core.stroke import stroke_now_kernel
from daisy_runtime.core.walk_tick import foothold_offsets
from daisy_runtime.ports import GaitTargets
from daisy_runtime.runtime.gait_phase import (  # noqa: F401 (moved there)
    HANDOVER_S,
    LEGS_MOVE_S,
    LEGS_PERIOD_S,
    LOAD_BAND_RAD,
    Phase,
)

_NO_PHASE = np.zeros(6)
_ALL_DOWN = np.ones(6, dtype=bool)


class GaitOffsets:
    def _offsets(self, stance: np.ndarray) -> None:
        """Per-leg foothold offsets in force after a tick with this stance, with the resets
        and latches of IV-C (`walk_tick.foothold_offsets`, which the walking tick calls)."""
        t = self.targets
        self._take_offsets(
            foothold_offsets(
                stance,
                self._stance,
                self.swing_id,
                t.swing_id,
                t.dx_m,
                t.dy_m,
                self._landed_dx,
                self._landed_dy,
                self.lift_dy,
            )
        )
        self._stance = stance

    def _take_offsets(self, offsets: tuple) -> None:
        # New arrays, each assigned whole: other tasks may be reading the old ones.
        (
            self.swing_id,
            self._landed_dx,
            self._landed_dy,
            self.lift_dy,
            self.active_dx,
            self.active_dy,
        ) = offsets

    def _stroke_now(self, body_shift_m: float) -> np.ndarray:
        """(6, 6) a, b, c_x (Eq. 10-11, for the offsets in force now and this body shift, m) and
        the nominal c_y, rad: the CPG's targets but the attitude correction; then the
        steering's map of theta1 (`stroke.stroke_now_kernel`). Recomputed only
        when an offset, a swing's progress or the shift changes (do not modify the array).

        A grounded leg's stroke is Eq. 11's for the offsets it landed with. A swing's offsets
        go from those it lifted off with to its own corrected ones with the (1 - cos psi) / 2
        profile of its theta1 sweep, as its track does (`swing_track`): the stroke under a
        lifting foot is the one it stood on, the stroke under a landing foot the corrected
        one. Eq. 11's stroke switched at lift-off (the reset of IV-C) would move the lifting
        foot by the whole reset within the CPG's tau, faster than an elbow can follow."""
        out = self.last_output
        n, p, g = self.nominal, self.nominal_params, self.geom
        # without blended resets a swing's stroke is its corrected one from lift-off on
        blended = self.blended_resets
        return stroke_now_kernel(
            _NO_PHASE if out is None else out.phase,
            _ALL_DOWN if out is None else out.stance,
            self._landed_dx if blended else self.active_dx,
            self.active_dx,
            self.lift_dy if blended else self.active_dy,
            self.active_dy,
            self.stride_landed,
            self.stride_target,
            float(n.stride_m),
            n.u_back_m,
            float(body_shift_m),
            n.track_y_m,
            g.base_xy_m[:, 1],
            g.side,
            p.b,
            p.c_y,
            float(g.foot_forward_offset_m),
        )

    def cpg_targets(self, targets: GaitTargets | None = None) -> CpgParameters:
        """The CPG's parameter targets now: c_x and a (Eq. 10-11, `_stroke_now`) and the body
        shift of `targets` (default: the latest), c_y with the attitude correction (the walking
        tick adds it in its compiled call, the same sum)."""
        stack = self._stroke_now((self.targets if targets is None else targets).body_shift_m)
        stack = stack[:4].copy()
        stack[3] += self.c_y_offset
        return CpgParameters.from_array(stack, copy=False)
