"""Write the MJCF that `daisy-run --sim` builds at start, to look at or load in MuJoCo's viewer.

    python tools/export_mjcf.py --config configs/stairs.yaml --out /tmp/daisy [--seed N]

Writes DIR/scene.xml (light, terrain, including the robot) and DIR/daisy.xml (the robot, from
the scenario's robot file); `python -m mujoco.viewer --mjcf DIR/scene.xml` shows them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from daisy_runtime.apps.scenarios import load_scenario
from daisy_runtime.config import ConfigError
from daisy_runtime.sim.model import model_files
from daisy_runtime.sim.terrain import build_terrain


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, required=True, metavar="FILE")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR")
    parser.add_argument("--seed", type=int, default=0, help="the box field's seed")
    args = parser.parse_args(argv)
    try:
        scenario = load_scenario(args.config)
    except ConfigError as exc:
        print("\n".join(exc.problems), file=sys.stderr)
        return 2
    terrain = build_terrain(scenario.scenario.terrain, args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, text in model_files(scenario, terrain.mjcf).items():
        (args.out / name).write_text(text)
        print(f"wrote {args.out / name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
