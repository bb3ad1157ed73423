"""The figures of `daisy-bench` that need the wall clock or a fresh process: the real-time
scheduler's lateness against its bare loop, the runtime's share of a CPU core, peak memory and
the cold start.

- `bench_scheduler`: alternating windows of a real-time run of the stairs (adaptive, camera on,
  physics in its own thread) and the bare scheduler loop for as long: `scheduler_lateness_ratio`
  and, as information, the runtime windows' lateness pooled (`scheduler_lateness_ms`).
- `bench_cpu`: `daisy-run --rehearse` (the robot path: HEBI's API on a simulated network, the
  D435i through pyrealsense2) with the adaptive controller and a telemetry log, in a child
  process that samples its own threads' CPU time: `cpu_core_fraction` = the process's CPU time
  minus the simulator's threads' (physics, the simulated network, the simulated camera) over
  wall time, while the scheduler runs; and the same run's 200 Hz command stream
  (`command_stream`: its intervals, jitter and feedback-to-command latency).
- `bench_rss`: peak resident memory of a headless `daisy-run --sim` child;
  `bench_rss_growth`: its resident memory's growth over a long stepped run.
- `bench_cold_start`: `daisy-run --sim` with an empty kernel cache (a temporary
  `NUMBA_CACHE_DIR`) to its first walking tick, in seconds.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from daisy_runtime.apps.bench_baselines import (
    RATIO_FLOOR_MS,
    bare_lateness,
    floored_ratio,
    lateness_windows,
)
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.runtime.thread_plan import SWITCH_INTERVAL_S

# the simulator's threads in a rehearsal: not the runtime's cost (sim/rehearsal.py,
# sim/hebi_group.py, sim/d435i_device.py, sim/ray_cast.py)
SIM_THREADS = ("physics", "sim-hebi-feedback", "sim-d435i", "sim-raycast")
CPU_SAMPLE_S = 0.1
_MARK = "daisy-bench-cpu:"
_CLI = "import sys; from daisy_runtime.apps.cli import main; sys.exit(main(sys.argv[1:]))"


def _env() -> dict:
    return {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


# --- the scheduler against its bare loop -------------------------------------------------------


def bench_scheduler(
    config: Path, windows: int, window_s: float, fifo_priority: int | None, seed: int = 1
) -> dict:
    """`windows` alternating windows: a real-time run of `config` (adaptive) of window_s (s)
    (from the stand-up; its sit-down after), then the bare loop at the 50 Hz task's rate,
    priority and spin for as long as that run's ticks lasted."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from daisy_runtime.sim import launch

    scenario = load_scenario(config)
    if fifo_priority is not None:
        scenario = scenario.model_copy(
            update={"rates": scenario.rates.model_copy(update={"fifo_priority": fifo_priority})}
        )
    rates = scenario.rates
    spin_s = rates.spin_ms / 1e3
    pooled: list[np.ndarray] = []
    counts = {"ticks": 0, "missed_ticks": 0, "overruns": 0}
    fifo: dict = {}

    def bare(seconds: float) -> np.ndarray:
        samples, _ = bare_lateness(rates.base_rate_hz, seconds, rates.fifo_priority, spin_s)
        return samples

    def run() -> tuple[np.ndarray, float]:
        backend = launch.make_sim(scenario, seed)
        runtime = Runtime(
            scenario, backend.drivers, backend.observer, "adaptive", seed, progress=False
        )
        launch.run_realtime(runtime, backend, window_s)
        cpg = {s.name: s for s in runtime.scheduler.stats()}["cpg"]
        counts["ticks"] += cpg.ticks
        counts["missed_ticks"] += cpg.skipped
        counts["overruns"] += cpg.overruns
        fifo.update(runtime.scheduler.fifo_status)
        samples = runtime.scheduler.lateness_ms("cpg")
        pooled.append(samples)
        return samples, cpg.ticks / rates.base_rate_hz  # the stand-up and sit-down included

    ratio = lateness_windows(windows, bare, run)
    every = np.concatenate(pooled)
    p50, p99 = np.percentile(every, [50.0, 99.0])
    return {
        "scheduler_lateness_ratio": ratio,
        "scheduler_lateness_ms": {
            "p50": float(p50),
            "p99": float(p99),
            "max": float(every.max()),
            **counts,
            "windows": windows,
            "sched_fifo": fifo.get("cpg") is True,
            "sched_fifo_status": {k: (v if v is True else str(v)) for k, v in fifo.items()},
            "switch_interval_ms": 1e3 * SWITCH_INTERVAL_S,
            "spin_ms": rates.spin_ms,
        },
    }


# --- the runtime's share of a core ------------------------------------------------------------


def _cpu_s(stat_path: str) -> float | None:
    """utime + stime (s) of a /proc stat file (a process or one of its threads)."""
    try:
        text = Path(stat_path).read_text()
    except OSError:
        return None
    fields = text.rsplit(")", 1)[1].split()  # after the command name, which may hold spaces
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


class ThreadCpuSampler:
    """Samples, every CPU_SAMPLE_S, the process's CPU time (dead threads included), each
    simulator thread's (SIM_THREADS) and its own, while the scheduler's 50 Hz thread lives."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, float, dict[int, float]]] = []
        self.names: dict[int, str] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="bench-cpu-sampler", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def _run(self) -> None:
        own = threading.get_native_id()
        while not self._stop.wait(CPU_SAMPLE_S):
            live = {t.native_id: t.name for t in threading.enumerate() if t.native_id}
            if "scheduler-cpg" not in live.values():
                continue
            wall = time.monotonic()
            total = _cpu_s("/proc/self/stat")
            threads = {}
            for tid, name in live.items():
                if name in SIM_THREADS or tid == own:
                    cpu = _cpu_s(f"/proc/self/task/{tid}/stat")
                    if cpu is not None:
                        threads[tid], self.names[tid] = cpu, name
            if total is not None:
                self.samples.append((wall, total, threads))

    def result(self) -> dict:
        """cpu_core_fraction and how it is made, over the samples taken."""
        if len(self.samples) < 2:
            raise RuntimeError("cpu_core_fraction: the scheduler ran for less than two samples")
        (w0, c0, t0), (w1, c1, t1) = self.samples[0], self.samples[-1]
        excluded: dict[str, float] = {}
        for tid, cpu in t1.items():
            name = self.names[tid]
            excluded[name] = excluded.get(name, 0.0) + cpu - t0.get(tid, 0.0)
        wall = w1 - w0
        process = c1 - c0
        runtime = process - sum(excluded.values())
        return {
            "value": runtime / wall,
            "wall_s": wall,
            "process_cpu_s": process,
            "excluded_cpu_s": excluded,
            "process_core_fraction": process / wall,
        }


def cpu_child(argv: list[str]) -> int:
    """In a child process: daisy-run's main with a `ThreadCpuSampler`; prints the result."""
    from daisy_runtime.apps.cli import main

    sampler = ThreadCpuSampler()
    sampler.start()
    code = main(argv)
    sampler.stop()
    print(_MARK + json.dumps(sampler.result()), flush=True)
    return code


def bench_cpu(config: Path, duration_s: float) -> dict:
    """`daisy-run --rehearse` of `config` (adaptive, a telemetry log) for duration_s (s) in a
    child process: `cpu_core_fraction`."""
    with tempfile.TemporaryDirectory() as tmp:
        run = [
            "--rehearse",
            "--config",
            str(config),
            "--controller",
            "adaptive",
            "--duration",
            str(duration_s),
            "--log",
            str(Path(tmp) / "cpu.mcap"),
            "--summary",
            str(Path(tmp) / "summary.json"),
        ]
        code = "import sys; from daisy_runtime.apps.bench_realtime import cpu_child; "
        code += "sys.exit(cpu_child(sys.argv[1:]))"
        done = subprocess.run(
            [sys.executable, "-c", code, *run],
            env=_env(),
            capture_output=True,
            text=True,
            check=False,
            cwd=tmp,
        )
        lines = [ln for ln in done.stdout.splitlines() if ln.startswith(_MARK)]
        if done.returncode != 0 or not lines:
            raise RuntimeError(
                f"daisy-run --rehearse for cpu_core_fraction failed ({done.returncode}): "
                f"{done.stderr[-500:]}"
            )
        stream = json.loads((Path(tmp) / "summary.json").read_text())["command_stream"]
    figure = json.loads(lines[-1][len(_MARK) :])
    figure["run"] = "daisy-run " + " ".join(run[:-4]) + " --log FILE"
    # the same run's 200 Hz stream, as the simulated HEBI network's feedback thread sent it;
    # its baseline: the messages it is sent from (a handler that sent at once would be as steady)
    jitter, bare = stream["jitter_ms"]["p99"], stream["feedback_jitter_ms"]["p99"]
    return {
        "cpu_core_fraction": figure,
        "command_stream": {**stream, "run": figure["run"]},
        "command_stream_jitter_ratio": {
            "value": floored_ratio(jitter, bare),
            "command_p99_ms": jitter,
            "feedback_p99_ms": bare,
            "floor_ms": RATIO_FLOOR_MS,
        },
    }


# --- memory --------------------------------------------------------------------------------------


def _sim_run(config: Path, duration_s: float) -> list[str]:
    return [
        "--sim",
        "--headless",
        "--config",
        str(config),
        "--controller",
        "adaptive",
        "--seed",
        "1",
        "--duration",
        str(duration_s),
    ]


_RSS_MARK = "daisy-bench-rss-kb:"
# VmHWM, the peak RSS of this process's own memory: getrusage's ru_maxrss is floored, on Linux,
# by the RSS the parent had when it forked the child
_HWM = "int(next(l for l in open('/proc/self/status') if l.startswith('VmHWM')).split()[1])"
_RSS_CHILD = (
    "import sys; from daisy_runtime.apps.cli import main; code = main(sys.argv[1:]); "
    f"print({_RSS_MARK!r} + str({_HWM})); sys.exit(code)"
)


def bench_rss(config: Path, duration_s: float) -> dict:
    """Peak RSS (MB) of `daisy-run --sim --headless` for `duration_s` in a child process, as
    the child itself reports it at its end."""
    cmd = [sys.executable, "-c", _RSS_CHILD, *_sim_run(config, duration_s)]
    done = subprocess.run(cmd, env=_env(), capture_output=True, text=True, check=False)
    said = [ln for ln in done.stdout.splitlines() if ln.startswith(_RSS_MARK)]
    if done.returncode != 0 or not said:
        raise RuntimeError(f"daisy-run for rss_mb failed ({done.returncode}): {done.stderr[-500:]}")
    peak = int(said[-1][len(_RSS_MARK) :]) / 1024.0
    return {
        "rss_mb": {
            "value": peak,
            "peak": peak,
            "duration_s": duration_s,
            "run": "daisy-run " + " ".join(cmd[3:]),
        }
    }


_PROGRESS = re.compile(r"^sim\s+([0-9.]+) s")


def _rss_kb(pid: int) -> int | None:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return None
    line = next((ln for ln in text.splitlines() if ln.startswith("VmRSS")), None)
    return int(line.split()[1]) if line else None


ENDLESS_COURSE_M = 100.0  # the schema's longest course: 30 min of walking end before it
# the schema's highest winding limit: the simulated modules' thermal model (estimated: HEBI
# publishes no continuous torque) trips the 140 C watchdog after 142 s of walking on the flat
ENDLESS_WINDING_LIMIT_C = 200.0


def _endless(config: Path, tmp: Path) -> Path:
    """`config` for a long run, as a scenario file in `tmp`: its course as long as the schema
    allows (a run ends at the course's end), the winding watchdog at ENDLESS_WINDING_LIMIT_C,
    its robot file by absolute path."""
    raw = yaml.safe_load(config.read_text())
    raw["robot"] = str((config.parent / raw["robot"]).resolve())
    raw["scenario"]["terrain"]["course_length_m"] = ENDLESS_COURSE_M
    raw.setdefault("safety", {})["max_winding_temp_c"] = ENDLESS_WINDING_LIMIT_C
    out = tmp / f"endless_{config.name}"
    out.write_text(yaml.safe_dump(raw, sort_keys=False))
    return out


def bench_rss_growth(config: Path, duration_s: float) -> dict:
    """RSS of a `daisy-run --sim --headless` child of `duration_s` simulated seconds on
    `config`'s terrain made endless, sampled at each of its progress lines (every 0.5 s of
    wall): the slope of a line fitted over the run's second half, in MB per hour of simulated
    time (the ticks of an hour on the robot). Raises when the run ends early."""
    samples: list[tuple[float, float]] = []  # (sim s, MB)
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-c", _CLI, *_sim_run(_endless(config, Path(tmp)), duration_s)]
        with subprocess.Popen(
            cmd, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
        ) as child:
            assert child.stderr is not None
            for line in child.stderr:
                m = _PROGRESS.match(line)
                kb = _rss_kb(child.pid) if m else None
                if m and kb is not None:
                    samples.append((float(m.group(1)), kb / 1024.0))
    if child.returncode != 0 or len(samples) < 8:
        raise RuntimeError(f"rss_growth_mb_per_h: daisy-run failed ({child.returncode})")
    if samples[-1][0] < 0.95 * duration_s:  # a fall or the course's end stopped it
        raise RuntimeError(
            f"rss_growth_mb_per_h: the run ended at {samples[-1][0]:.0f} s of {duration_s:.0f}"
        )
    t, mb = np.array(samples).T
    half = t >= t[-1] / 2.0
    slope_mb_per_s = float(np.polyfit(t[half], mb[half], 1)[0])
    return {
        "rss_growth_mb_per_h": {
            "value": slope_mb_per_s * 3600.0,
            "rss_start_mb": float(mb[0]),
            "rss_half_mb": float(mb[half][0]),
            "rss_end_mb": float(mb[-1]),
            "simulated_s": float(t[-1]),
            "samples": len(samples),
            "course_m": ENDLESS_COURSE_M,
            "winding_limit_c": ENDLESS_WINDING_LIMIT_C,
            "run": "daisy-run " + " ".join(cmd[3:]),
        }
    }


IMPORTS = (
    "numpy",
    "numba",
    "mujoco",
    "hebi",
    "pyrealsense2",
    "daisy_runtime.runtime.runtime",
    "daisy_runtime.sim.launch",
)


def bench_imports() -> dict:
    """Peak RSS (MB) of a fresh interpreter that imports one module, for each of IMPORTS,
    above a bare interpreter's: what each dependency (with what it imports) costs."""

    def peak_mb(module: str | None) -> float:
        load = f"import {module}; " if module else ""
        code = f"{load}print({_HWM})"
        done = subprocess.run(
            [sys.executable, "-c", code], env=_env(), capture_output=True, text=True, check=True
        )
        return int(done.stdout.split()[-1]) / 1024.0

    bare = peak_mb(None)
    return {
        "rss_imports_mb": {
            "interpreter": bare,
            **{m: peak_mb(m) - bare for m in IMPORTS},
        }
    }


# --- the cold start ------------------------------------------------------------------------------

WALKING_LINE = "-> walk"  # the gait task's INFO line at its first walking tick


def bench_cold_start(config: Path, jit_too: bool = False) -> dict:
    """`daisy-run --sim --headless -v` of `config` with an empty kernel cache: seconds from the
    process's start to the gait task's first walking tick (its log line), then the same with
    the cache that run left (warm), for comparison. The kernels are as installed (`kernels`:
    built ahead of time, or numba's JIT); with `jit_too`, also a cold start on numba's JIT."""
    from daisy_runtime.core.kernels import MODE_ENV, mode

    out = {}
    runs = [("cold", {}), ("warm", {})]
    if jit_too:
        runs += [("jit_cold", {MODE_ENV: "jit"}), ("jit_warm", {MODE_ENV: "jit"})]
    with tempfile.TemporaryDirectory() as cache:
        for key, extra in runs:
            env = {**_env(), "NUMBA_CACHE_DIR": cache, **extra}
            out[key] = _seconds_to_walking(config, env)
    kernels, why = mode()
    return {
        "cold_start_s": {
            "value": out["cold"],
            "warm_start_s": out["warm"],
            "kernels": kernels,
            "kernels_why": why,
            **(
                {"jit_cold_start_s": out["jit_cold"], "jit_warm_start_s": out["jit_warm"]}
                if jit_too
                else {}
            ),
            "run": f"NUMBA_CACHE_DIR=<empty> daisy-run --sim --headless -v --config {config}",
        }
    }


def _seconds_to_walking(config: Path, env: dict) -> float:
    cmd = [sys.executable, "-c", _CLI, *_sim_run(config, 12.0), "-v"]
    t0 = time.perf_counter()
    with subprocess.Popen(
        cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True
    ) as child:
        assert child.stderr is not None
        for line in child.stderr:
            if WALKING_LINE in line:
                seconds = time.perf_counter() - t0
                child.kill()
                return seconds
        child.wait()
    raise RuntimeError(f"cold_start_s: daisy-run never walked ({child.returncode})")
