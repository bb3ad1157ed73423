"""`daisy-experiment limit-cycle`: the paper's Fig. 3, one oscillator switched between two
limit cycles (core/limit_cycle.py), plotted and reported."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path


def limit_cycle(out: Path) -> int:
    """Fig. 3 into `out` (the plot, results.json, report.md); 0, or 2 without matplotlib."""
    from daisy_runtime.core.limit_cycle import plot, simulate

    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        print(
            "daisy-experiment limit-cycle: needs matplotlib: pip install -e '.[plot]'",
            file=sys.stderr,
        )
        return 2
    out.mkdir(parents=True, exist_ok=True)
    res = simulate(20.0, 4 * math.pi)
    plot(res, out / "limit_cycle.png", plt)
    doc = {
        "experiment": "limit-cycle",
        "settle_s": res["settle_s"],
        "before": res["before"].round(5).tolist(),
        "after": res["after"].round(5).tolist(),
    }
    (out / "results.json").write_text(json.dumps(doc) + "\n")
    (out / "report.md").write_text(
        "# daisy-experiment limit-cycle (Fig. 3)\n\nOne oscillator switched at t1 = 20 s from "
        "a=2, b=6, c_x=0 to a=1.5, b=6, c_x=2 (oscillator units, Table I gains): the state "
        f"reaches the new cycle (|H - 1| < 0.05 for good) {res['settle_s']:.2f} s after the "
        "switch. The paper's Fig. 3 shows the same switch converging within about one period "
        f"({2 * math.pi:.2f} s). Plot: limit_cycle.png\n"
    )
    print(
        f"daisy-experiment limit-cycle: settles {res['settle_s']:.2f} s after the switch; "
        f"wrote {out}/limit_cycle.png, report.md, results.json"
    )
    return 0
