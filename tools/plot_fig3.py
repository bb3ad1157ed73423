"""Reproduce the paper's Fig. 3: one oscillator switched from a=2, b=6, c_x=0 to a=1.5, b=6, c_x=2.

    python tools/plot_fig3.py --out fig3.png [--switch-at 20]

Runs the CPG of daisy_runtime.core.cpg in the authors' oscillator units (scale 1, Table I gains),
prints how long the state takes to reach the new cycle (|H - mu^2| < 0.05 for good) and writes a
PNG of the trajectory over both limit cycles. Needs the `plot` extra (matplotlib).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from daisy_runtime.core.limit_cycle import plot, simulate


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
    plot(res, args.out, plt)
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
