"""Compare the two weight feed-forwards of the stand-up (`startup.feed_forward`) in simulation.

HEBI's kit adds the body's weight only after standing (`after_standing`); the default phases it
in as the feet take the load (`with_load`). For each, on the flat and stairs scenarios and the
given seeds, this prints the worst joint tracking error during the stand-up, whether the robot
stood (the body's height when walking began) and the tracking watchdog's trips.

    python tools/compare_stand_up.py [--seeds 0 1] [--duration 12]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.runtime.runtime import Runtime
from daisy_runtime.sim.launch import make_sim

CONFIGS = Path(__file__).resolve().parent.parent / "configs"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--duration", type=float, default=12.0)
    args = parser.parse_args()
    print("scenario  feed_forward    seed  stand-up max error (rad)  standing height (m)  trips")
    for name in ("flat", "stairs"):
        for mode in ("after_standing", "with_load"):
            for seed in args.seeds:
                sc = load_scenario(CONFIGS / f"{name}.yaml")
                sc = sc.model_copy(
                    update={"startup": sc.startup.model_copy(update={"feed_forward": mode})}
                )
                backend = make_sim(sc, seed, depth_camera=False)
                rt = Runtime(
                    sc, backend.drivers, backend.observer, "open-loop", seed, progress=False
                )
                s = rt.run_stepped(args.duration, backend.world.step_to)
                height = s["standing_height_m"]
                trips = sum(e["tripped"] for e in s["safety_events"] if e["watchdog"] == "tracking")
                print(
                    f"{name:9s} {mode:15s} {seed:4d}  {s['tracking_max_rad']['stand_up']:24.3f}"
                    f"  {'did not stand' if height is None else f'{height:.3f}':>19s}  {trips}"
                )


if __name__ == "__main__":
    main()
