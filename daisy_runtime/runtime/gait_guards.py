"""The gait task's guards: the modules' own reports, stale or missing feedback, a command gap past
the modules' lifetime, the tracking watchdog, and the `--legs` sweep; each a defined reaction."""

from __future__ import annotations

import logging
from dataclasses import replace

import numpy as np

from daisy_runtime.core.finite import all_finite
from daisy_runtime.core.kernels import kernel
from daisy_runtime.core.posture import (
    leg_sweep,
    ramp_to,
)
from daisy_runtime.messages import ActuatorCommand, ActuatorFeedback
from daisy_runtime.runtime.gait_phase import LEGS_MOVE_S, LEGS_PERIOD_S, Phase

log = logging.getLogger("daisy_runtime.runtime.gait_task")  # the gait task's log


_EVERY_LEG = np.ones(6, dtype=bool)


@kernel()
def watched_error(position_rad, sent_rad, watched):
    """|position - sent| (18,) rad on the legs `watched` ((6,) bool; NaN on the others), and
    its largest value ignoring NaN (0.0 when none is finite), as numpy's nanmax gives it."""
    err = np.full(position_rad.size, np.nan)
    worst, any_finite = -np.inf, False
    for i in range(position_rad.size):
        if watched[i // 3]:
            e = abs(position_rad[i] - sent_rad[i])
            err[i] = e
            any_finite = any_finite or np.isfinite(e)
            if e > worst:
                worst = e
    return err, worst if any_finite else 0.0


class GaitGuards:
    def _modules_check(self, t_s: float, fb: ActuatorFeedback) -> bool:
        """The modules' own reports (M-stop, supply, windings, the lifetime lock) through
        their watchdogs, and the reactions; True: nothing is to be sent this tick."""
        status = self._status
        if status is None or self.watchdogs is None:
            return False
        for e in self.watchdogs.modules(t_s, status, self.gate.names):
            log.log(
                logging.ERROR if e.tripped else logging.WARNING,
                "t=%.2f s: %s watchdog: %s: %s",
                t_s,
                e.watchdog,
                e.detail,
                e.reaction,
            )
            if not e.tripped:
                continue
            if e.watchdog in ("voltage", "winding_temperature"):
                self._stop_requested = True
            elif e.watchdog == "lifetime_lock":
                self._led("fault")
                self.abort_requested = True
                self._enter(Phase.DONE, t_s, fb.position_rad)
        if self.watchdogs.tripped["mstop"]:
            if self.phase is not Phase.LIMP:
                if self.phase is Phase.WALK:
                    self._events.append("stop_walking")
                self._enter(Phase.LIMP, t_s, fb.position_rad)
                self._led("fault")
            return True  # the modules have let go: nothing is sent
        if self.phase is Phase.LIMP:  # released
            if self._stop_requested:
                self._enter(Phase.DONE, t_s, fb.position_rad)  # already down
                return True
            if self.legs is not None:  # one-leg tests: the legs start again from where they hang
                self.gate.reset()
                self._last_q = self._sent_before = self._last_sent_s = None
                self._enter(Phase.LEGS, t_s, fb.position_rad)
                return False
            self._resync(t_s, fb)
        return False

    def _resync(self, t_s: float, fb: ActuatorFeedback) -> None:
        """The modules went limp (M-stop, a stall past the command lifetime): for
        RESYNC_HOLD_S the measured pose is held (nothing jumps), with the weight feed-forward
        of the feet it stands on; then it sits down (the rest pose is the one start the
        stand-up is known from) and waits for a new go; no ramp carries over."""
        self.gate.reset()
        self._last_q = self._sent_before = self._last_sent_s = None
        self._ff_start_s = None  # the feed-forward ramps in afresh
        self._enter(Phase.RESYNC, t_s, fb.position_rad)
        self._led("standing")
        self.go_requested = False  # it walks again only on a new go

    def _resync_after_gap(self, t_s: float, fb: ActuatorFeedback) -> None:
        """No command for longer than the modules' lifetime (the process stalled): they let
        go; re-sync from where they are before moving."""
        last = self._last_sent_s
        moving = (
            Phase.RESYNC,
            Phase.STAND_UP,
            Phase.STANDING,
            Phase.WALK,
            Phase.SIT_DOWN,
            Phase.LEGS,
        )
        if last is None or self.phase not in moving or t_s - last <= self.lifetime_s:
            return
        log.error(
            "t=%.2f s: no command for %.2f s (lifetime %.2f s): the modules let go; re-syncing",
            t_s,
            t_s - last,
            self.lifetime_s,
        )
        if self.phase is Phase.WALK:
            self._events.append("stop_walking")
        self.gate.reset()
        self._last_q = self._sent_before = self._last_sent_s = None
        if self.phase is Phase.SIT_DOWN:  # on down from where it is
            self._sit_down(t_s, fb.position_rad, then_wait=self._sit_then_wait)
        elif self.phase is Phase.LEGS:  # the legs start again from where they hang
            self._enter(Phase.LEGS, t_s, fb.position_rad)
        else:
            self._resync(t_s, fb)

    def _track(self, t_s: float, fb: ActuatorFeedback) -> None:
        """The tracking watchdog on the command the modules are reaching now (the one before
        the newest: the stream lags it by a period), while walking on the grounded legs only,
        not while sitting down;
        the worst error per phase is kept."""
        sent = self._sent_before
        self._sent_before = self._last_q if self.phase is not Phase.LEGS else self._legs_q
        if sent is None or self.watchdogs is None:
            return
        out = self.last_output
        # a swing that meets an obstacle is the terrain's, not a module's: while walking, the
        # legs that carry the body are watched
        watched = out.stance if self.phase is Phase.WALK and out is not None else _EVERY_LEG
        err, worst = watched_error(fb.position_rad, sent, watched)
        key = self.phase.value
        self.tracking_max_rad[key] = max(self.tracking_max_rad.get(key, 0.0), worst)
        if self.phase is Phase.SIT_DOWN:
            # sitting down is the watchdog's reaction already; from a walking pose (a tripod
            # in the air, on steps) the ground stops feet the plan lowers, not a failed module
            err = np.full(18, np.nan)
        event = self.watchdogs.tracking(t_s, err, self.gate.names)
        if event is not None and event.tripped:
            log.error("t=%.2f s: tracking watchdog: %s: %s", t_s, event.detail, event.reaction)
            if self.phase is Phase.LEGS:  # a leg in the air: stop commanding it, no sit-down
                self._enter(Phase.DONE, t_s, fb.position_rad)
                return
            if self.phase is Phase.WALK:
                self._events.append("stop_walking")
            self._stop_requested = True
            if self.phase is not Phase.SIT_DOWN:
                self._sit_down(t_s, fb.position_rad)

    def _legs_tick(self, t_s: float, elapsed: float, fb: ActuatorFeedback) -> None:
        """`--legs`: the chosen legs move from where they hang to the stroke's centre lifted
        clear, then sweep their base joint across the stroke; the others get no position."""
        on = self._legs_mask
        centre = self._legs_centre
        if elapsed < LEGS_MOVE_S:
            q = ramp_to(self._from_q, centre, elapsed, LEGS_MOVE_S)
        else:
            q = leg_sweep(centre, self._legs_amplitude, elapsed - LEGS_MOVE_S, LEGS_PERIOD_S)
        if self._stop_requested:
            self._enter(Phase.DONE, t_s, fb.position_rad)
            return
        full = np.where(on, q, fb.position_rad)
        safe = self.gate.check(full, t_s)
        if safe is None:
            return
        velocity = np.zeros(18) if self._last_q is None else (safe - self._last_q) / self.dt
        velocity = self.gate.velocity(velocity, t_s)
        nan = np.full(18, np.nan)
        self._legs_q = np.where(on, safe, np.nan)
        self._last_q = safe
        self._last_cmd = ActuatorCommand(self._legs_q, np.where(on, velocity, np.nan), nan)
        self._last_sent_s = t_s
        self._effects.append(("command", self._last_cmd))
        self._track(t_s, fb)

    def _fill_silent(self, t_s: float, fb: ActuatorFeedback) -> ActuatorFeedback:
        """Feedback with the modules missing from it (NaN, as HEBI reports them) filled from the
        last finite measurement, else the last command, else zero: the statics and IK need
        every joint. The driver's error fault stops the walk; this only keeps the tick safe."""
        q = fb.position_rad
        if all_finite((q,)):
            self._last_finite_q = q
            return fb
        bad = ~np.isfinite(q)
        fill = self._last_finite_q if self._last_finite_q is not None else self._last_q
        fill = np.zeros(18) if fill is None else fill
        if not self._silent_logged:
            log.error(
                "t=%.2f s: no position from modules %s: their last known angles are used",
                t_s,
                [self.gate.names[i] for i in np.flatnonzero(bad)],
            )
            self._silent_logged = True
        return replace(
            fb,
            position_rad=np.where(bad, fill, q),
            velocity_rad_s=np.where(np.isfinite(fb.velocity_rad_s), fb.velocity_rad_s, 0.0),
            effort_nm=np.where(np.isfinite(fb.effort_nm), fb.effort_nm, 0.0),
        )

    def _feedback_stale(self, t_s: float, fb) -> bool:
        """The feedback watchdog (safety.py), every tick: stale feedback holds the last command
        (walking stops); when feedback is back the robot sits down from where it stands."""
        if self.watchdogs is None:
            return False
        age = t_s - fb.stamp_s
        event = self.watchdogs.feedback(t_s, age)
        if event is not None:
            log.error("t=%.2f s: %s: %s", t_s, event.detail, event.reaction)
        stale = age > self.watchdogs.cfg.feedback_timeout_s
        if stale and self.phase in (
            Phase.STAND_UP,
            Phase.STANDING,
            Phase.WALK,
            Phase.SIT_DOWN,
            Phase.RESYNC,
            Phase.LEGS,
        ):
            if self.phase is Phase.WALK:
                self._events.append("stop_walking")
            held = self._last_q if self._last_q is not None else fb.position_rad
            self._enter(Phase.HOLD, t_s, held)
        if self.phase is not Phase.HOLD:
            return False
        if stale:
            last = self._last_cmd
            if last is not None:  # the same targets, still: the command lifetime stays alive
                self._effects.append(("command", replace(last, velocity_rad_s=np.zeros(18))))
            return True
        # feedback is back: sit down from where the joints are (on the robot no command went
        # out without feedback, so the modules may have let go: nothing carries over)
        self._stop_requested = True
        self.gate.reset()
        self._last_q = self._sent_before = self._last_sent_s = None
        if self.legs is not None:
            self._enter(Phase.DONE, t_s, fb.position_rad)  # a leg in the air: no sit-down
        else:
            self._sit_down(t_s, fb.position_rad)
        return False

    def _unreachable(self, t_s: float, reachable: np.ndarray) -> None:
        """The IK took the nearest angle, or the level stance's the least knee bend
        (`JointCommand.reachable`): counted, and logged once per leg and run."""
        self.ik_unreachable += 1
        for leg in np.flatnonzero(~reachable & ~self._ik_logged):
            log.warning(
                "t=%.2f s: leg %d: foot out of the leg's reach; nearest angle", t_s, leg + 1
            )
        self._ik_logged |= ~reachable
