"""How a real-time run's task threads are arranged around the 50 Hz task, whose lateness the
robot feels: their SCHED_FIFO priorities, their release phases, the interpreter's switch
interval and the first deadline's lead. One interpreter lock serves every thread, so a thread
running Python when the 50 Hz deadline comes makes that task wait; each choice here keeps the
lock free at those instants (daisy-bench's scheduler_lateness_ratio measures it)."""

from __future__ import annotations

from daisy_runtime.config import Rates

# How long a thread may hold the GIL while another waits for it (CPython's default is 5 ms, a
# quarter of a 50 Hz period).
SWITCH_INTERVAL_S = 0.0005
# The first deadline this long after the run starts: the threads are up before it (starting
# one takes ~0.2 ms here, which made every run's first tick its latest).
START_LEAD_S = 0.005


def fifo_priorities(rates: Rates) -> dict[str, int] | None:
    """Task name -> SCHED_FIFO priority (None: none asked): the 50 Hz task and the odometry
    highest, then the supervisor, the planner, the map."""
    prio = rates.fifo_priority
    if prio is None:
        return None
    return {
        "cpg": prio,
        "odometry": prio,
        "supervisor": prio - 5,
        "foothold": prio - 10,
        "map": prio - 20,
    }


def release_phases(rates: Rates, names: list[str]) -> dict[str, float]:
    """Task name -> release phase (s): every task but the 50 Hz one half a base period after
    the grid's deadlines, so that its Python runs between the 50 Hz task's deadlines, not across
    them. Such a task still runs its grid tick: it reads the reader's cache of that tick where
    the 50 Hz task filled it, else the newest sample, whose age against the tick's time then
    reads up to half a period short (the supervisor's odometry and IMU timeouts are 0.5 s)."""
    half = 0.5 / rates.base_rate_hz
    return {name: half for name in names if name != "cpg"}
