"""What a run reports: the progress line, the summary's keys beyond RunSummary's, the record
the fault judge weighs."""

from __future__ import annotations

import sys
import time
from dataclasses import asdict

from daisy_runtime.runtime.record import RunRecord


class RunReport:
    def _progress(self, t_s: float) -> None:
        if not self.progress:
            return
        wall = time.perf_counter()
        if wall - self._last_print < 0.5 and not self.gait.done:
            return
        self._last_print = wall
        dist, _ = self.summary.progress()
        rtf = t_s / max(wall - self._wall_start, 1e-9)
        clock = f"t {t_s:7.1f} s"
        if self.mode == "sim":
            clock = f"sim {t_s:7.1f} s  {rtf:6.1f}x real time"
        print(
            f"{clock}  distance {dist:6.3f} m  [{self.gait.phase.value}]",
            file=sys.stderr,
            flush=True,
        )

    def _finish(self, sim_time_s: float) -> dict:
        self.summary.sim_time_s = sim_time_s
        self.summary.wall_time_s = time.perf_counter() - self._wall_start
        self.summary.loops = {
            s.name: {
                k: v
                for k, v in s.as_dict().items()
                if k
                in ("rate_hz", "ticks", "overruns", "lateness_p99_ms", "exec_p99_ms", "exec_max_ms")
            }
            for s in self.scheduler.stats()
        }
        self._progress_final()
        out = {"mode": self.mode, "started": True, **self.summary.as_dict()}
        out.update(self._robot_keys())
        out["tracking_max_rad"] = dict(self.gait.tracking_max_rad)
        out["handover_peak_speed_rad_s"] = self.gait.handover_peak_rad_s
        out["standing_height_m"] = self.standing_height_m
        out["phases"] = [{"time_s": t, "phase": p} for t, p in self.gait.phases]
        out["controller_stats"] = {
            **asdict(self.mapper.stats),
            **asdict(self.planner.stats),
            "clipped_fraction": self.planner.stats.clipped_fraction,
        }
        out["safety_events"] = [asdict(e) for e in self.watchdogs.events]
        if self.telemetry is not None:
            out["telemetry"] = asdict(self.telemetry.stats)
        if self.scenario.faults and self.judge is not None:
            out["faults"] = self.judge(self.run_record(started=True, end_s=sim_time_s))
        return out

    def run_record(self, started: bool, end_s: float) -> RunRecord:
        """What the run did that the fault judge (apps/faults.py) weighs."""
        return RunRecord(
            safety_events=self.watchdogs.events,
            driver_faults=self.driver_faults,
            started=started,
            commanded=self.gait.last_command is not None,
            fell_at_s=self.fell_at_s,
            end_s=end_s,
            camera_present=self.drivers.depth_camera is not None,
            tracking_camera=self.scenario.robot.sensors.odometry == "t265",
            teleop_expiry_s=self.scenario.teleop.expiry_s if self.teleop else None,
            teleop_first_s=self.teleop_first_s,
        )

    def _robot_keys(self) -> dict:
        """The robot path's summary keys (the robot and the rehearsal): the start-up checks
        and what went over the wire."""
        if self.mode == "sim":
            return {}
        a = self.drivers.actuators
        return {
            "startup_checks": [asdict(c) for c in self.startup_checks],
            "commands_sent": a.commands_sent,
            "led_messages": a.led_messages,
            "feedback_messages": a.feedback_messages,
            # the 200 Hz stream: intervals, jitter, and the feedback-to-command latency
            **(
                {"command_stream": a.stream_timing.summary()} if hasattr(a, "stream_timing") else {}
            ),
        }

    def failed_start_summary(self, reason: str) -> dict:
        """What a refused start-up leaves to report: why, and the faults' reactions."""
        out = {
            "mode": self.mode,
            "scenario": self.summary.scenario,
            "controller": self.summary.controller,
            "seed": self.summary.seed,
            "started": False,
            "startup_error": reason,
            **self._robot_keys(),
        }
        if self.scenario.faults and self.judge is not None:
            out["faults"] = self.judge(self.run_record(started=False, end_s=0.0))
        return out

    def _progress_final(self) -> None:
        if self.progress:
            self._last_print = 0.0
            self._progress(self.scheduler.now_s)
