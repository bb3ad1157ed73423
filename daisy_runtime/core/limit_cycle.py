"""The paper's Fig. 3: one oscillator switched from a=2, b=6, c_x=0 to a=1.5, b=6, c_x=2.

Runs `cpg.step` in the authors' oscillator units (scale 1, Table I gains alpha 0.3, beta 150),
as `tools/plot_fig3.py` and `daisy-experiment limit-cycle` plot it.
"""

from __future__ import annotations

import numpy as np

from daisy_runtime.core.cpg import CpgGains, CpgParameters, CpgState, step, with_params

DT_S = 0.02
FIRST = {"a": 2.0, "b": 6.0, "c_x": 0.0}
SECOND = {"a": 1.5, "b": 6.0, "c_x": 2.0}


def _params(p: dict) -> CpgParameters:
    one = np.ones(1)
    return CpgParameters(a=p["a"] * one, b=p["b"] * one, c_x=p["c_x"] * one, c_y=0.0 * one)


def fig3_gains() -> CpgGains:
    """One uncoupled oscillator in the authors' units (scale 1) with Table I's alpha and beta."""
    return CpgGains(
        omega0_rad_s=1.0,
        alpha=np.array([0.3]),
        beta=np.array([150.0]),
        mu=1.0,
        coupling=0.0,
        phase_matrix=np.zeros((1, 1)),
        parameter_tau_s=0.1,
        scale=1.0,
    )


def simulate(switch_at_s: float, after_s: float) -> dict[str, np.ndarray | float]:
    """(theta1, theta2) before and after the switch at switch_at_s (oscillator units), and
    `settle_s`: how long after the switch |H - mu^2| stays >= 0.05 (s)."""
    gains = fig3_gains()
    first, second = _params(FIRST), _params(SECOND)
    state = CpgState(theta=np.array([[1.9, 0.0]]), params=first)
    before, after, h_after = [state.theta[0].copy()], [], []
    for _ in range(int(round(switch_at_s / DT_S))):
        state, _ = step(state, first, gains, DT_S)
        before.append(state.theta[0].copy())
    state = with_params(state, second)
    for _ in range(int(round(after_s / DT_S))):
        state, out = step(state, second, gains, DT_S)
        after.append(state.theta[0].copy())
        h_after.append(out.hamiltonian[0])
    err = np.abs(np.asarray(h_after) - 1.0)
    outside = np.flatnonzero(err >= 0.05)
    settle = 0.0 if outside.size == 0 else (outside[-1] + 1) * DT_S
    return {"before": np.asarray(before), "after": np.asarray(after), "settle_s": settle}


def plot(result: dict, path, plt) -> None:
    """Fig. 3 as a PNG at `path` (matplotlib.pyplot passed in: plotting is an extra)."""
    psi = np.linspace(0, 2 * np.pi, 200)
    fig, ax = plt.subplots(figsize=(9, 6))
    for p, colour, n in ((FIRST, "b-", 1), (SECOND, "r-", 2)):
        ax.plot(
            p["a"] * np.cos(psi) + p["c_x"],
            p["b"] * np.sin(psi),
            colour,
            lw=1,
            label=f"cycle {n}: a={p['a']:g}, b={p['b']:g}, c_x={p['c_x']:g}",
        )
    b, a = result["before"], result["after"]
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
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
