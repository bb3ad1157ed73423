"""`daisy-replay PATH.mcap [--plot DIR] [--json PATH]`: what a logged run did.

Prints the run (scenario, controller, seed), its duration, every channel's message count and
rate, and its events: watchdog trips and clears, the command gate's counts, telemetry drops.
`--plot DIR` writes PNGs: joint tracking (command against feedback), CPG phases, body attitude,
footholds over the last elevation map. A log cut short (a crash, kill -9) is read up to its
last complete chunk and said to be truncated.

Exit status: 0 read, 2 not a readable MCAP file.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.exceptions import InvalidMagic, McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from mcap_protobuf.decoder import DecoderFactory

EXIT_OK, EXIT_BAD_FILE = 0, 2


@dataclass
class Log:
    """A log read back: per topic, (log_time s, decoded message) in file order."""

    path: Path
    messages: dict[str, list[tuple[float, object]]] = field(default_factory=dict)
    schemas: dict[str, str] = field(default_factory=dict)  # topic -> schema name
    truncated: str | None = None  # why reading stopped early, None when the file is whole

    def times(self, topic: str) -> np.ndarray:
        return np.array([t for t, _ in self.messages.get(topic, [])])

    def json(self, topic: str) -> list[dict]:
        return [m for _, m in self.messages.get(topic, [])]


def read(path: Path, topics: set[str] | None = None) -> Log:
    """Every message of `path` (those of `topics` when given), decoded: JSON channels to dicts,
    protobuf (foxglove schemas) through the schemas stored in the file. A file cut short is
    read to its last complete record."""
    log = Log(Path(path))
    decoders, schemas, channels = {}, {}, {}
    factory = DecoderFactory()
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, skip_magic=False).records:
                if isinstance(record, Schema):
                    schemas[record.id] = record
                elif isinstance(record, Channel):
                    channels[record.id] = record
                    schema = schemas.get(record.schema_id)
                    log.schemas[record.topic] = "" if schema is None else schema.name
                    if record.message_encoding == "json":
                        decoders[record.id] = json.loads
                    else:
                        decoders[record.id] = factory.decoder_for(record.message_encoding, schema)
                elif isinstance(record, Message):
                    topic = channels[record.channel_id].topic
                    if topics is not None and topic not in topics:
                        continue
                    decode = decoders[record.channel_id]
                    msg = decode(record.data) if decode is not None else record.data
                    log.messages.setdefault(topic, []).append((record.log_time / 1e9, msg))
        except InvalidMagic:
            raise  # not MCAP at all
        except (McapError, EOFError, ValueError) as exc:  # cut short: what was complete
            log.truncated = f"{type(exc).__name__}: {exc}"
    return log


def summary(log: Log) -> dict:
    """Duration, per-topic counts and rates, and the events (JSON-ready)."""
    all_t = [t for msgs in log.messages.values() for t, _ in msgs]
    t0, t1 = (min(all_t), max(all_t)) if all_t else (0.0, 0.0)
    topics = {}
    for topic, msgs in sorted(log.messages.items()):
        t = np.array([m[0] for m in msgs])
        span = t[-1] - t[0] if len(t) > 1 else 0.0
        topics[topic] = {
            "messages": len(msgs),
            "rate_hz": (len(msgs) - 1) / span if span > 0 else None,
            "schema": log.schemas.get(topic, ""),
        }
    config = log.json("/config")
    run = config[0] if config else {}
    gate = log.json("/gate")
    scheduler = log.json("/scheduler")
    return {
        "file": str(log.path),
        "truncated": log.truncated,
        "scenario": run.get("scenario", {}).get("scenario", {}).get("name"),
        "controller": run.get("controller"),
        "seed": run.get("seed"),
        "duration_s": t1 - t0,
        "topics": topics,
        "watchdog_events": [
            {k: e[k] for k in ("t_s", "watchdog", "tripped", "reaction", "detail")}
            for e in log.json("/watchdog")
        ],
        "gate": {k: v for k, v in gate[-1].items() if k != "t_s"} if gate else {},
        "telemetry": scheduler[-1]["telemetry"] if scheduler else {},
    }


def print_summary(s: dict, out=None) -> None:
    out = sys.stdout if out is None else out
    p = lambda *a: print(*a, file=out)  # noqa: E731
    p(
        f"{s['file']}: {s['scenario']} ({s['controller']}, seed {s['seed']}), "
        f"{s['duration_s']:.2f} s" + (f"; TRUNCATED ({s['truncated']})" if s["truncated"] else "")
    )
    p(f"{'topic':<18} {'messages':>8} {'rate (Hz)':>10}  schema")
    for topic, t in s["topics"].items():
        rate = "-" if t["rate_hz"] is None else f"{t['rate_hz']:.2f}"
        p(f"{topic:<18} {t['messages']:>8} {rate:>10}  {t['schema']}")
    events = s["watchdog_events"]
    p(f"watchdog events: {len(events)}")
    for e in events:
        state = "tripped" if e["tripped"] else "cleared"
        p(f"  t={e['t_s']:.2f} s {e['watchdog']} {state}: {e['detail']} ({e['reaction']})")
    p("command gate: " + (", ".join(f"{k} {v}" for k, v in s["gate"].items()) or "no cuts"))
    if s["telemetry"]:
        t = s["telemetry"]
        p(
            f"telemetry: {t['written']} written, {t['dropped']} dropped, {t['failed']} failed "
            "(at the last scheduler record)"
        )


# --- plots -----------------------------------------------------------------------------------


def plots(log: Log, out: Path) -> list[Path]:
    """joint_tracking.png, phases.png, attitude.png, footholds.png in `out` (matplotlib)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    written = []
    t0 = min((msgs[0][0] for msgs in log.messages.values() if msgs), default=0.0)

    def save(fig, name):
        written.append(out / name)
        fig.savefig(written[-1], dpi=100, bbox_inches="tight")
        plt.close(fig)

    cmd, fb = log.json("/joints/command"), log.json("/joints/feedback")
    if cmd and fb:
        tc, tf = log.times("/joints/command") - t0, log.times("/joints/feedback") - t0
        qc = np.array([m["position_rad"] for m in cmd])
        qf = np.array([m["position_rad"] for m in fb])
        fig, axes = plt.subplots(6, 3, figsize=(14, 12), sharex=True)
        for j in range(18):
            ax = axes[j // 3, j % 3]
            ax.plot(tc, qc[:, j], lw=0.8, label="command")
            ax.plot(tf, qf[:, j], lw=0.8, ls="--", label="feedback")
            ax.set_ylabel(f"L{j // 3 + 1} {('base', 'shoulder', 'elbow')[j % 3]} (rad)", fontsize=7)
        axes[0, 0].legend(fontsize=7)
        axes[-1, 1].set_xlabel("time (s)")
        fig.suptitle("joint tracking: command against feedback")
        save(fig, "joint_tracking.png")
    cpg = [m for m in log.json("/cpg") if "phase_rad" in m]
    if cpg:
        t = np.array([m["t_s"] for m in cpg]) - (log.json("/cpg")[0]["t_s"])
        phase = np.array([m["phase_rad"] for m in cpg])
        stance = np.array([m["stance"] for m in cpg])
        fig, ax = plt.subplots(figsize=(12, 5))
        for i in range(phase.shape[1]):
            ax.plot(t, phase[:, i] + 2 * math.pi * i, lw=0.8, label=f"leg {i + 1}")
            ax.fill_between(
                t, 2 * math.pi * i, 2 * math.pi * i + 2 * math.pi * stance[:, i], alpha=0.1
            )
        ax.set_xlabel("time (s)")
        ax.set_ylabel("phase psi (rad), offset 2 pi per leg; shaded: stance")
        ax.legend(fontsize=7, loc="upper right")
        save(fig, "phases.png")
    imu = log.json("/imu")
    if imu:
        t = log.times("/imu") - t0
        q = np.array([m["orientation_wxyz"] for m in imu])
        w, x, y, z = q.T
        roll = np.degrees(np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y)))
        pitch = np.degrees(np.arcsin(np.clip(2 * (w * y - z * x), -1, 1)))
        fig, ax = plt.subplots(figsize=(12, 4))
        ax.plot(t, roll, label="roll")
        ax.plot(t, pitch, label="pitch (> 0 nose down)")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("deg")
        ax.legend()
        ax.set_title("body attitude (IMU)")
        save(fig, "attitude.png")
    grids = log.messages.get("/map/elevation", [])
    odo = log.json("/odometry")
    if grids or odo:
        fig, ax = plt.subplots(figsize=(9, 8))
        if grids:
            g = grids[-1][1]
            h = np.frombuffer(g.data, dtype=np.float32).reshape(-1, g.column_count)
            x0, y0, res = g.pose.position.x, g.pose.position.y, g.cell_size.x
            im = ax.imshow(
                h,
                origin="lower",
                cmap="terrain",
                extent=(x0, x0 + res * h.shape[1], y0, y0 + res * h.shape[0]),
            )
            fig.colorbar(im, ax=ax, label="elevation (m), last map")
        if odo:
            p = np.array([m["position_m"] for m in odo])
            ax.plot(p[:, 0], p[:, 1], "k-", lw=1, label="body (odometry)")
        for name, color in (("footholds_predicted", "red"), ("footholds_corrected", "lime")):
            xy = _scene_points(log, name)
            if len(xy):
                ax.plot(xy[:, 0], xy[:, 1], ".", ms=3, color=color, label=name.replace("_", " "))
        ax.set_aspect("equal")
        ax.set_xlabel("x (m, odom)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=7, loc="upper left")
        ax.set_title("footholds over the elevation map")
        save(fig, "footholds.png")
    return written


def _scene_points(log: Log, entity_id: str) -> np.ndarray:
    """Every sphere's xy of the /footholds entities named `entity_id`, (n, 2)."""
    pts = [
        (s.pose.position.x, s.pose.position.y)
        for _, update in log.messages.get("/footholds", [])
        for e in update.entities
        if e.id == entity_id
        for s in e.spheres
    ]
    return np.array(pts).reshape(-1, 2)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="daisy-replay", description=__doc__.splitlines()[0])
    ap.add_argument("path", type=Path, metavar="PATH.mcap")
    ap.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write PNG plots here")
    ap.add_argument("--json", type=Path, default=None, metavar="PATH", help="the summary as JSON")
    args = ap.parse_args(argv)
    try:
        log = read(args.path)
    except (OSError, McapError, EOFError, ValueError) as exc:
        print(f"daisy-replay: {args.path}: not a readable MCAP file: {exc}", file=sys.stderr)
        return EXIT_BAD_FILE
    s = summary(log)
    print_summary(s)
    if args.json is not None:
        args.json.write_text(json.dumps(s, indent=1) + "\n")
    if args.plot is not None:
        try:
            written = plots(log, args.plot)
        except ImportError:
            print(
                "daisy-replay: --plot needs matplotlib: pip install -e '.[plot]'", file=sys.stderr
            )
            return EXIT_BAD_FILE
        print("plots: " + ", ".join(str(p) for p in written))
    return EXIT_OK


if __name__ == "__main__":
    sys.exit(main())
