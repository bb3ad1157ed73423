"""The paper's claims judged on `daisy-experiment` results: each claim with its measured value,
its goal and a verdict (`met` / `not met`), paired per seed where the claim compares the two
controllers.

    python -m daisy_runtime.apps.experiment_claims RESULTS.json [...] [--out claims.md]

A results file is judged by its course: the paper's box field and stairs (`obstacles.yaml`,
`stairs.yaml`) against the issue's gates for them, any other course (the extra courses in
configs/) against the gates for courses beyond the paper's. The goals are the issue's (19);
acceleration is the simulator's ground truth (`body_acc_true_*`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PAPER_OPEN_LOOP_STAIRS = {"acc_mean": 0.0698, "acc_peak": 1.0632}  # Table III, m/s^2


@dataclass(frozen=True)
class Claim:
    course: str
    claim: str
    value: str
    goal: str
    met: bool


def _by_seed(results: list[dict], controller: str) -> dict[int, dict]:
    return {r["seed"]: r["summary"] for r in results if r["controller"] == controller}


def paired_difference(results: list[dict], key: str) -> tuple[float, float, int]:
    """Adaptive minus open loop of a summary key, paired per seed: (mean, standard error, n)
    over the seeds both controllers ran with a finite value."""
    a, o = _by_seed(results, "adaptive"), _by_seed(results, "open-loop")
    diffs = [
        a[s][key] - o[s][key]
        for s in sorted(set(a) & set(o))
        if a[s].get(key) is not None and o[s].get(key) is not None
    ]
    if len(diffs) < 2:
        return math.nan, math.nan, len(diffs)
    d = np.asarray(diffs, float)
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(len(d))), len(d)


def _mean(results: list[dict], controller: str, key: str) -> float:
    v = [s[key] for s in _by_seed(results, controller).values() if s.get(key) is not None]
    return float(np.mean(v)) if v else math.nan


def _success(results: list[dict], controller: str) -> float:
    return _mean(results, controller, "success")


def _clipped(results: list[dict]) -> float:
    """The adaptive runs' clipped fraction over all their correction steps."""
    stats = [s["controller_stats"] for s in _by_seed(results, "adaptive").values()]
    steps = sum(c.get("descent_steps", 0) for c in stats)
    clipped = sum(c.get("clipped_steps", 0) for c in stats)
    return clipped / steps if steps else 0.0


def _acc_claims(course: str, results: list[dict]) -> list[Claim]:
    out = []
    for key, word in (("body_acc_true_mean_mps2", "mean"), ("body_acc_true_peak_mps2", "peak")):
        diff, se, n = paired_difference(results, key)
        out.append(
            Claim(
                course,
                f"adaptive {word} acceleration lower, paired per seed",
                f"{diff:+.3f} m/s^2 (SE {se:.3f}, {n} seeds)",
                "difference < -2 SE",
                bool(diff < -2 * se),
            )
        )
    return out


def judge(course: str, paper_course: str | None, results: list[dict]) -> list[Claim]:
    """The claims of one course; paper_course: `obstacles`, `stairs` or None (beyond the
    paper's)."""
    fail_a = _mean(results, "adaptive", "failed_footholds")
    fail_o = _mean(results, "open-loop", "failed_footholds")
    succ_a, succ_o = _success(results, "adaptive"), _success(results, "open-loop")
    claims: list[Claim] = []
    if paper_course == "obstacles":
        claims += [
            Claim(
                course,
                "adaptive failed footholds per run",
                f"{fail_a:.2f}",
                "<= 0.5",
                fail_a <= 0.5,
            ),
            Claim(
                course,
                "adaptive failed footholds / open loop's",
                f"{fail_a / fail_o:.2f} ({fail_a:.2f} / {fail_o:.2f})",
                "<= 0.1",
                fail_a <= 0.1 * fail_o,
            ),
        ]
    if paper_course == "stairs":
        acc_o = _mean(results, "open-loop", "body_acc_true_mean_mps2")
        peak_o = _mean(results, "open-loop", "body_acc_true_peak_mps2")
        ref_m, ref_p = PAPER_OPEN_LOOP_STAIRS["acc_mean"], PAPER_OPEN_LOOP_STAIRS["acc_peak"]
        claims += [
            Claim(course, "adaptive success", f"{succ_a:.0%}", ">= 95 %", succ_a >= 0.95),
            Claim(
                course,
                "open-loop mean acceleration vs the paper's 0.070",
                f"{acc_o:.3f} m/s^2 (x{acc_o / ref_m:.1f})",
                "within x2",
                ref_m / 2 <= acc_o <= ref_m * 2,
            ),
            Claim(
                course,
                "open-loop peak acceleration (mean of trials) vs the paper's 1.06",
                f"{peak_o:.2f} m/s^2 (x{peak_o / ref_p:.1f})",
                "within x3",
                ref_p / 3 <= peak_o <= ref_p * 3,
            ),
        ]
    if paper_course is not None:
        clipped = _clipped(results)
        claims += _acc_claims(course, results)
        claims.append(
            Claim(course, "clipped_fraction (adaptive)", f"{clipped:.3f}", "< 0.2", clipped < 0.2)
        )
        return claims
    return [
        Claim(course, "adaptive success", f"{succ_a:.0%}", ">= 95 %", succ_a >= 0.95),
        Claim(
            course,
            "adaptive success >= open loop's",
            f"{succ_a:.0%} vs {succ_o:.0%}",
            ">=",
            succ_a >= succ_o,
        ),
        Claim(
            course,
            "adaptive failed footholds / open loop's",
            f"{fail_a / fail_o:.2f} ({fail_a:.1f} / {fail_o:.1f})",
            "<= 0.5",
            fail_a <= 0.5 * fail_o,
        ),
    ]


def course_of(data: dict) -> tuple[str, str | None]:
    """(course name: the config's stem, the paper's course it is or None)."""
    stem = Path(data["config"]).stem
    return stem, stem if stem in ("obstacles", "stairs") else None


def table(claims: list[Claim], sources: list[str]) -> str:
    lines = [
        "# The paper's claims on the reporting seeds",
        "",
        "Judged by `python -m daisy_runtime.apps.experiment_claims` from: "
        + ", ".join(f"`{s}`" for s in sources)
        + ". Acceleration is the simulator's ground truth; paired claims compare the two "
        "controllers seed by seed (adaptive minus open loop, its standard error over seeds).",
        "",
        "| course | claim | value | goal | verdict |",
        "|---|---|---|---|---|",
    ]
    for c in claims:
        verdict = "met" if c.met else "not met"
        lines.append(f"| {c.course} | {c.claim} | {c.value} | {c.goal} | {verdict} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="experiment_claims", description=__doc__.splitlines()[0])
    p.add_argument("results", nargs="+", type=Path, help="results.json of daisy-experiment")
    p.add_argument("--out", type=Path, default=None, help="write the table here (markdown)")
    args = p.parse_args(argv)
    claims: list[Claim] = []
    for path in args.results:
        try:
            data = json.loads(path.read_text())
            course, paper = course_of(data)
            claims += judge(course, paper, data["results"])
        except (OSError, ValueError, KeyError) as exc:
            print(f"{path}: not a daisy-experiment results file ({exc})", file=sys.stderr)
            return 2
        if data.get("seeds_role") != "reporting":
            print(f"{path}: seeds {data.get('seeds')} are not the reporting seeds", file=sys.stderr)
    text = table(claims, [str(p) for p in args.results])
    if args.out:
        args.out.write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
