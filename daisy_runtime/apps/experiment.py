"""`daisy-experiment`: the paper's Tables II and III and Fig. 3, regenerated in simulation.

    daisy-experiment {obstacles,stairs,limit-cycle} [--trials N] [--seed-base S] [--out DIR]
                     [--workers K] [--ray [ADDRESS]] [--sweep KEY=V1,V2,...] [--duration S]

`obstacles` (Table II) and `stairs` (Table III) run N seeds (seed-base .. seed-base + N - 1) of
the open-loop and the adaptive controller on the stepped simulator, each trial a fresh process
task (a local process pool of K workers, or Ray), and write to DIR:

- `results.json`: every trial's summary and trace, and the aggregates per controller (and per
  sweep value). Wall times live under each trial's `timing` only: the rest is a function of the
  seeds and the code (tested).
- `report.md`: the tables beside the paper's numbers, and where ours differ, why.
- PNG plots: body paths over the terrain with the footholds (failed ones marked), the body
  acceleration traces, and for `limit-cycle` Fig. 3.

Ray is an optional extra (`pip install -e '.[ray]'`); without `--ray` nothing imports it.
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

from daisy_runtime.apps.experiment_ablation import ABLATIONS, ablation_table, row_overrides
from daisy_runtime.apps.experiment_ablation import KEY as ABLATE_KEY
from daisy_runtime.apps.experiment_limit_cycle import limit_cycle
from daisy_runtime.apps.experiment_paper import (  # noqa: F401 (moved there)
    PAPER,
)
from daisy_runtime.apps.experiment_report import (  # noqa: F401 (moved there)
    _common,
    _failure_causes,
    _fmt,
    _mean_std,
    aggregate,
    plots,
    report,
    verdict,
)
from daisy_runtime.apps.experiment_seeds import REPORTING_SEEDS, code_version, seed_problem
from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.config import SHIPPED_CONFIGS, ConfigError, Scenario

CONTROLLERS = ("open-loop", "adaptive")
CONFIGS = {"obstacles": "obstacles.yaml", "stairs": "stairs.yaml"}
# the terrain each experiment scores and reports on: `--config` may name any course of it
# (configs/stairs_steep.yaml, stairs_mixed.yaml, obstacles_dense.yaml: beyond the paper's)
TERRAIN_KINDS = {"obstacles": "boxes", "stairs": "stairs"}
DURATION_S = {"obstacles": 150.0, "stairs": 150.0}
EXIT_OK, EXIT_USAGE = 0, 2
TIMING_KEYS = ("wall_time_s", "real_time_factor", "loops")  # machine-bound: not reproducible


# --- config overrides (--sweep) ------------------------------------------------------------------


def parse_sweep(text: str) -> tuple[str, list]:
    """'controller.zeta=0.25,0.5' -> ('controller.zeta_m4', [1e-4, 2e-4]) (YAML scalars)."""
    import yaml

    key, sep, values = text.partition("=")
    if not sep or not key or not values:
        raise ValueError(
            f"--sweep {text!r}: expected KEY=V1,V2,... (e.g. controller.zeta=0.25,0.5)"
        )

    def scalar(v: str):
        value = yaml.safe_load(v)
        if isinstance(value, str):  # YAML 1.1 reads 1e-4 (no dot) as a string
            try:
                return float(value)
            except ValueError:
                return value
        return value

    return key.strip(), [scalar(v) for v in values.split(",")]


def with_override(scenario: Scenario, key: str, value) -> Scenario:
    """The scenario with the dotted `key` set to `value`, validated again; ValueError naming
    the key when it does not exist or the value is refused."""
    data = scenario.model_dump()
    node = data
    parts = key.split(".")
    for i, part in enumerate(parts):
        if not isinstance(node, dict) or part not in node:
            where = ".".join(parts[:i]) or "the scenario"
            near = difflib.get_close_matches(part, list(node) if isinstance(node, dict) else [])
            hint = f" (did you mean {'.'.join([*parts[:i], near[0]])}?)" if near else ""
            raise ValueError(f"--sweep {key}: no key {part!r} in {where}{hint}")
        if i < len(parts) - 1:
            node = node[part]
    node[parts[-1]] = value
    try:
        return type(scenario).model_validate(data)
    except Exception as exc:  # pydantic's ValidationError: say which key and value
        raise ValueError(f"--sweep {key}={value!r}: {exc}") from None


# --- one trial (in a worker process) -------------------------------------------------------------


def ablated(scenario: Scenario, row: str) -> Scenario:
    """The scenario with an ablation row's overrides (experiment_ablation.ABLATIONS)."""
    for key, value in row_overrides(row):
        scenario = with_override(scenario, key, value)
    return scenario


def run_trial(task: dict) -> dict:
    """One stepped run; `task` = experiment, config, controller, seed, duration_s, sweep (key,
    value or None). Returns the run's summary with `trace` (body path at 10 Hz, footholds, body
    acceleration at 50 Hz) and `timing` (wall-clock figures)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    import logging

    # a trial's warnings and watchdog trips are results: its summary counts and lists them
    # (the level restored after: a trial run in the caller's process leaves its logging alone)
    package_log = logging.getLogger("daisy_runtime")
    level = package_log.level
    package_log.setLevel(logging.CRITICAL)
    try:
        return _trial(task)
    finally:
        package_log.setLevel(level)


def _trial(task: dict) -> dict:
    from daisy_runtime.runtime.runtime import Runtime, after_task
    from daisy_runtime.runtime.teleop import scripted_source
    from daisy_runtime.sim.launch import make_sim

    scenario = load_scenario(task["config"])
    if task["sweep"] is not None and task["sweep"][0] == ABLATE_KEY:
        scenario = ablated(scenario, task["sweep"][1])
    elif task["sweep"] is not None:
        scenario = with_override(scenario, *task["sweep"])
    backend = make_sim(scenario, task["seed"])
    path: list[tuple[float, float, float]] = []
    holder: list = []

    def sample(t_s):
        pos, _ = backend.observer.body_pose()
        path.append((round(t_s, 3), round(float(pos[0]), 4), round(float(pos[1]), 4)))

    runtime = Runtime(
        scenario,
        backend.drivers,
        backend.observer,
        task["controller"],
        task["seed"],
        progress=False,
        wrap_task=after_task("supervisor", sample),
        teleop=scripted_source(scenario),  # a course's route (configs/*_route.yaml), if any
    )
    holder.append(runtime)
    runtime.summary.acc_samples.keep()  # the trace's series (a daisy-run keeps its summary only)
    summary = runtime.run_stepped(task["duration_s"], backend.world.step_to)
    footholds = [
        {
            "t_s": round(td.time_s, 3),
            "leg": td.leg + 1,
            "xy_m": [round(float(td.position_m[0]), 4), round(float(td.position_m[1]), 4)],
            "dangerous": bool(td.dangerous),
        }
        for td in backend.world.touchdowns
    ]
    acc = [round(float(a), 5) for a in runtime.summary.acc_samples]
    # the 50 Hz task's achieved rate: ticks per simulated second (stepped: by construction)
    summary["control_hz"] = summary["loops"]["cpg"]["ticks"] / summary["sim_time_s"]
    timing = {k: summary.pop(k) for k in TIMING_KEYS if k in summary}
    return {
        **{k: task[k] for k in ("experiment", "controller", "seed")},
        "sweep": None
        if task["sweep"] is None
        else {"key": task["sweep"][0], "value": task["sweep"][1]},
        "summary": summary,
        "trace": {"body_path": path, "footholds": footholds, "body_acc_mps2_50hz": acc},
        "timing": timing,
    }


def run_trial_on_node(task: dict) -> dict:
    """`run_trial` as a Ray task: its `timing` says which node ran it (`node_id`)."""
    import ray

    result = run_trial(task)
    result["timing"]["node_id"] = ray.get_runtime_context().get_node_id()
    return result


# --- running many ---------------------------------------------------------------------------------


def _progress(done: int, total: int, started: float, out=sys.stderr) -> None:
    width = 30
    filled = int(width * done / max(total, 1))
    elapsed = time.perf_counter() - started
    eta = elapsed / done * (total - done) if done else float("nan")
    print(
        f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total} trials, "
        f"{elapsed:.0f} s, eta {eta:.0f} s",
        end="" if done < total else "\n",
        file=out,
        flush=True,
    )


def run_local(tasks: list[dict], workers: int, progress: Callable = _progress) -> list[dict]:
    """Every task on a pool of `workers` processes (spawned: no forked MuJoCo or numba state);
    results in task order."""
    results: list[dict | None] = [None] * len(tasks)
    started = time.perf_counter()
    progress(0, len(tasks), started)
    if workers <= 1:
        for i, task in enumerate(tasks):
            results[i] = run_trial(task)
            progress(i + 1, len(tasks), started)
        return results  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("spawn")) as pool:
        futures = {pool.submit(run_trial, t): i for i, t in enumerate(tasks)}
        for n, fut in enumerate(as_completed(futures), start=1):
            results[futures[fut]] = fut.result()
            progress(n, len(tasks), started)
    return results  # type: ignore[return-value]


def run_ray(tasks: list[dict], address: str | None, progress: Callable = _progress) -> list[dict]:
    """Every task as a Ray task: a local instance (address None) or the cluster at `address`."""
    try:
        import ray
    except ImportError:
        raise RuntimeError("--ray needs Ray: pip install -e '.[ray]'") from None
    ray.init(address=address, ignore_reinit_error=True, log_to_driver=False)
    try:
        # spread over the cluster's nodes rather than packing the first
        remote = ray.remote(run_trial_on_node).options(scheduling_strategy="SPREAD")
        refs = [remote.remote(t) for t in tasks]
        index = {ref: i for i, ref in enumerate(refs)}
        results: list[dict | None] = [None] * len(tasks)
        started, pending = time.perf_counter(), list(refs)
        progress(0, len(tasks), started)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            results[index[ready[0]]] = ray.get(ready[0])
            progress(len(tasks) - len(pending), len(tasks), started)
    finally:
        ray.shutdown()  # disconnects; a local instance started here stops with it
    return results  # type: ignore[return-value]


# --- aggregation ---------------------------------------------------------------------------------


# --- the command ---------------------------------------------------------------------------------


def tasks_for(
    experiment: str,
    config: Path,
    trials: int,
    seed_base: int,
    duration_s: float,
    sweep: tuple[str, list] | None,
) -> list[dict]:
    if sweep is not None and sweep[0] == ABLATE_KEY:  # the rows run the adaptive controller
        rows = [
            {**base, "controller": "adaptive", "sweep": (ABLATE_KEY, name)}
            for name in sweep[1]
            for base in tasks_for(experiment, config, trials, seed_base, duration_s, None)
            if base["controller"] == "adaptive"
        ]
        return tasks_for(experiment, config, trials, seed_base, duration_s, None) + rows
    values = [None] if sweep is None else [(sweep[0], v) for v in sweep[1]]
    return [
        {
            "experiment": experiment,
            "config": str(config),
            "controller": c,
            "seed": seed,
            "duration_s": duration_s,
            "sweep": v,
        }
        for v in values
        for c in CONTROLLERS
        for seed in range(seed_base, seed_base + trials)
    ]


def course_problem(experiment: str, scenario: Scenario, config: Path) -> str | None:
    """What is wrong with running `experiment` on the scenario's course (None: nothing): its
    terrain must be the kind the experiment scores."""
    kind, wanted = scenario.scenario.terrain.kind, TERRAIN_KINDS[experiment]
    if kind == wanted:
        return None
    other = [name for name, k in TERRAIN_KINDS.items() if k == kind]
    hint = f": run it as `daisy-experiment {other[0]} --config {config}`" if other else ""
    return f"{config} is a {kind!r} course, not the {experiment} experiment's {wanted!r}{hint}"


def course_note(experiment: str, scenario: Scenario, config: Path) -> str:
    """report.md's line for a course other than the paper's."""
    return (
        f"Course: {config} (`{scenario.scenario.name}`), not the paper's "
        f"(configs/{CONFIGS[experiment]}): the paper's figures below are from its own course, "
        "and the notes that describe our copy of the paper's course do not describe this one."
    )


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="daisy-experiment", description=__doc__.splitlines()[0])
    p.add_argument("experiment", choices=("obstacles", "stairs", "limit-cycle"))
    p.add_argument("--trials", type=int, default=None, metavar="N", help="seeds per controller")
    p.add_argument(
        "--seed-base", type=int, default=None, metavar="S", help="first seed (development: 1-999)"
    )
    p.add_argument(
        "--reporting",
        action="store_true",
        help="the reported seeds (stairs 1000-1019, obstacles 2000-2019), nothing else",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: experiments/<experiment>)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=os.cpu_count() or 1,
        metavar="K",
        help="local worker processes",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run the trials on Ray: a local instance, or join the cluster at ADDRESS",
    )
    p.add_argument(
        "--sweep",
        default=None,
        metavar="KEY=V1,V2,...",
        help="repeat over config values, e.g. controller.zeta=0.25,0.5",
    )
    p.add_argument(
        "--ablate",
        action="store_true",
        help="also the adaptive controller with each mechanism beyond the paper off in turn",
    )
    p.add_argument(
        "--duration",
        type=float,
        default=None,
        metavar="S",
        help="simulated seconds per trial (default 150)",
    )
    p.add_argument(
        "--config",
        type=Path,
        default=None,
        metavar="FILE",
        help="scenario file of the experiment's terrain (default: configs/obstacles.yaml or "
        "stairs.yaml; also stairs_steep.yaml, stairs_mixed.yaml, obstacles_dense.yaml)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    ap = parser()
    args = ap.parse_args(sys.argv[1:] if argv is None else argv)
    out = args.out or Path("experiments") / args.experiment
    if args.experiment == "limit-cycle":
        return limit_cycle(out)
    kept = REPORTING_SEEDS[args.experiment]
    if args.seed_base is None:
        args.seed_base = kept.start if args.reporting else 1
    if args.trials is None:
        args.trials = len(kept) if args.reporting else 5
    if args.trials < 1 or args.workers < 1:
        ap.error("--trials and --workers must be at least 1")
    problem = seed_problem(args.experiment, args.seed_base, args.trials, args.reporting)
    if problem is not None:
        ap.error(problem)
    config = args.config or SHIPPED_CONFIGS / CONFIGS[args.experiment]
    try:
        scenario = load_scenario(config)
        sweep = None if args.sweep is None else parse_sweep(args.sweep)
        if args.ablate:
            if sweep is not None:
                ap.error("--ablate and --sweep cannot be combined")
            sweep = (ABLATE_KEY, list(ABLATIONS))
            for name in ABLATIONS:
                ablated(scenario, name)  # every row checked before any run
            sweep_checked = True
        else:
            sweep_checked = False
        if sweep is not None and not sweep_checked:
            for value in sweep[1]:
                with_override(scenario, sweep[0], value)  # every value checked before any run
    except ConfigError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        print(f"daisy-experiment: {exc}", file=sys.stderr)
        return EXIT_USAGE
    problem = course_problem(args.experiment, scenario, config)
    if problem is not None:
        print(f"daisy-experiment: {problem}", file=sys.stderr)
        return EXIT_USAGE
    duration = args.duration or DURATION_S[args.experiment]
    tasks = tasks_for(args.experiment, config, args.trials, args.seed_base, duration, sweep)
    started = time.perf_counter()
    try:
        if args.ray is not None:
            results = run_ray(tasks, args.ray or None)
        else:
            results = run_local(tasks, min(args.workers, len(tasks)))
    except RuntimeError as exc:
        print(f"daisy-experiment: {exc}", file=sys.stderr)
        return EXIT_USAGE
    elapsed = time.perf_counter() - started
    out.mkdir(parents=True, exist_ok=True)
    aggregates = aggregate(results)
    seeds = f"{args.seed_base}-{args.seed_base + args.trials - 1}"
    doc = {
        "experiment": args.experiment,
        "config": str(config),
        "trials": args.trials,
        "seeds": seeds,
        "seeds_role": "reporting" if args.reporting else "development",
        **code_version(),
        "duration_s": duration,
        "sweep": None if sweep is None else {"key": sweep[0], "values": sweep[1]},
        "aggregates": aggregates,
        "paper": PAPER[args.experiment],
        "results": results,
    }
    (out / "results.json").write_text(json.dumps(doc, indent=1) + "\n")
    text = report(args.experiment, aggregates, args.trials, seeds, elapsed)
    if Path(config).resolve() != (SHIPPED_CONFIGS / CONFIGS[args.experiment]).resolve():
        head, sep, rest = text.partition("\n\n")  # after the title
        text = f"{head}{sep}{course_note(args.experiment, scenario, config)}\n\n{rest}"
    if args.ablate:
        text += "\n" + "\n".join(ablation_table(aggregates, PAPER[args.experiment]))
    (out / "report.md").write_text(text)
    written = [out / "results.json", out / "report.md"]
    try:
        written += plots(args.experiment, results, out)
    except ImportError:
        print(
            "daisy-experiment: no plots (needs matplotlib: pip install -e '.[plot]')",
            file=sys.stderr,
        )
    print(
        f"daisy-experiment {args.experiment}: {len(results)} trials in {elapsed:.0f} s; wrote "
        + ", ".join(str(p) for p in written)
    )
    for key, a in aggregates.items():
        print(
            f"  {key}: success {a['success_rate']:.0%}, failed footholds "
            f"{_fmt(a['failed_footholds'])}, time to goal {_fmt(a['time_to_goal_s'])} s, "
            f"peak acc. {a['body_acc_peak_mps2']['mean']:.3f} m/s^2"
        )
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
