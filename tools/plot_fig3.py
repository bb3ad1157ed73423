"""Reproduce the paper's Fig. 3: one oscillator switched from a=2, b=6, c_x=0 to a=1.5, b=6, c_x=2.

    python tools/plot_fig3.py --out fig3.png [--switch-at 20]

Runs the CPG of daisy_runtime.cpg in the authors' oscillator units (scale 1, Table I gains),
prints how long the state takes to reach the new cycle (|H - mu^2| < 0.05 for good) and writes a
PNG of the trajectory over both limit cycles. Needs the `plot` extra (matplotlib).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from daisy_runtime.cpg import CpgGains, CpgParameters, CpgState, step, with_params

DT = 0.02


def simulate(switch_at_s: float, after_s: float) -> dict[str, np.ndarray | float]:
    gains = CpgGains(
        omega0_rad_s=1.0,
        alpha=np.array([0.3]),
        beta=np.array([150.0]),
        mu=1.0,
        coupling=0.0,
        phase_matrix=np.zeros((1, 1)),
        parameter_tau_s=0.1,
        scale=1.0,
    )
    one = np.ones(1)
    first = CpgParameters(a=2.0 * one, b=6.0 * one, c_x=0.0 * one, c_y=0.0 * one)
    second = CpgParameters(a=1.5 * one, b=6.0 * one, c_x=2.0 * one, c_y=0.0 * one)
    state = CpgState(theta=np.array([[1.9, 0.0]]), params=first)
    before, after, h_after = [state.theta[0].copy()], [], []
    for _ in range(int(round(switch_at_s / DT))):
        state, _ = step(state, first, gains, DT)
        before.append(state.theta[0].copy())
    state = with_params(state, second)
    for _ in range(int(round(after_s / DT))):
        state, out = step(state, second, gains, DT)
        after.append(state.theta[0].copy())
        h_after.append(out.hamiltonian[0])
    err = np.abs(np.asarray(h_after) - 1.0)
    outside = np.flatnonzero(err >= 0.05)
    settle = 0.0 if outside.size == 0 else (outside[-1] + 1) * DT
    return {"before": np.asarray(before), "after": np.asarray(after), "settle_s": settle}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True, help="PNG file to write")
    parser.add_argument("--switch-at", type=float, default=20.0, help="seconds before the switch")
    args = parser.parse_args(argv)
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print("plot_fig3: needs matplotlib: pip install -e '.[plot]'", file=sys.stderr)
        return 2
    period = 2 * np.pi
    res = simulate(args.switch_at, 2 * period)
    print(f"reached the new cycle (|H - 1| < 0.05 from then on) {res['settle_s']:.2f} s after the")
    print(f"switch; one period is {period:.2f} s")
    psi = np.linspace(0, 2 * np.pi, 200)
    fig, ax = plt.subplots(figsize=(9, 6))
    ax.plot(2 * np.cos(psi), 6 * np.sin(psi), "b-", lw=1, label="cycle 1: a=2, b=6, c_x=0")
    ax.plot(1.5 * np.cos(psi) + 2, 6 * np.sin(psi), "r-", lw=1, label="cycle 2: a=1.5, b=6, c_x=2")
    b, a = res["before"], res["after"]
    ax.plot(b[:, 0], b[:, 1], "c.", ms=2, label="trajectory before t1")
    ax.plot(a[:, 0], a[:, 1], "m.", ms=2, label="trajectory after t1")
    ax.plot(*b[0], "o", color="yellow", mec="green", ms=9, label="t0")
    ax.plot(*b[-1], "o", color="green", ms=9, label="t1 (switch)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("theta1 (oscillator units)")
    ax.set_ylabel("theta2 (oscillator units); c_y = 0 is the ground")
    ax.set_aspect("equal")
    ax.legend(loc="center left", bbox_to_anchor=(1.02, 0.5), fontsize=8)
    ax.set_title("Fig. 3 reproduced: foothold correction through c_x and a")
    fig.savefig(args.out, dpi=120, bbox_inches="tight")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
