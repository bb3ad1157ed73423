"""Where the runtime's per-run telemetry logs go, and keeping that directory within a disk quota.

A run writes `daisy-<mode>-<scenario>-<UTC stamp>.mcap` with two sidecars beside it: the run
summary (`.summary.json`) and the resolved config it ran with (`.config.yaml`), tied by a sha256.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import time
from pathlib import Path

log = logging.getLogger(__name__)

SIDECAR_SUFFIXES = (".summary.json", ".config.yaml")


def default_log_directory() -> Path:
    """`$XDG_STATE_HOME/daisy-runtime/logs` if that is set and absolute, else
    `~/.local/state/daisy-runtime/logs`: the user's state, never the working directory."""
    state = os.environ.get("XDG_STATE_HOME", "")
    if not os.path.isabs(state):  # the XDG spec ignores a relative XDG_STATE_HOME
        home = Path.home()
        if not home.is_absolute():  # a relative HOME would land in the checkout
            raise RuntimeError(f"no absolute home directory for the run logs: {str(home)!r}")
        state = home / ".local" / "state"
    return Path(state) / "daisy-runtime" / "logs"


def sidecar_paths(log_path: Path) -> tuple[Path, Path]:
    """`X.summary.json` and `X.config.yaml` beside the log `X.mcap`."""
    return tuple(log_path.with_suffix(suffix) for suffix in SIDECAR_SUFFIXES)


def new_run_log(directory: Path, scenario_name: str, mode: str, now: float | None = None) -> Path:
    """A path `daisy-<mode>-<scenario>-<UTC YYYYmmddTHHMMSSZ>.mcap` in `directory` (created with
    its parents) that does not exist yet, `-2`, `-3`, ... appended when taken.

    `now` is seconds since the epoch (default: the clock). The file itself is not created.
    """
    for part in (scenario_name, mode):
        if not part or "/" in part or os.sep in part:
            raise ValueError(f"not usable in a log file name: {part!r}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    base = f"daisy-{mode}-{scenario_name}-{time.strftime('%Y%m%dT%H%M%SZ', time.gmtime(now))}"
    n = 1
    while True:
        path = directory / (f"{base}.mcap" if n == 1 else f"{base}-{n}.mcap")
        if not any(p.exists() for p in (path, *sidecar_paths(path))):
            return path
        n += 1


def _run_files(log_path: Path) -> list[tuple[Path, int]]:
    """The run's files that exist (the log, then its sidecars), each with its size in bytes."""
    files = []
    for path in (log_path, *sidecar_paths(log_path)):
        try:
            files.append((path, path.stat().st_size))
        except FileNotFoundError:
            pass
    return files


def enforce_quota(directory: Path, quota_bytes: int, keep: Path | None) -> list[Path]:
    """Remove the oldest runs (mtime of the `.mcap`, ties by name) with their sidecars while the
    run logs in `directory` (`daisy-*.mcap` and sidecars) total more than `quota_bytes` bytes.

    Never removes the run `keep` (the one being written) or files that are not run logs. Each
    removal is logged as a warning. Returns the removed paths, oldest first.
    """
    if quota_bytes < 0:
        raise ValueError(f"quota_bytes must be >= 0, got {quota_bytes}")
    keep_resolved = Path(keep).resolve() if keep is not None else None
    runs = []
    for path in Path(directory).glob("daisy-*.mcap"):
        if path.is_symlink() or not path.is_file():
            continue
        try:
            runs.append((path.stat().st_mtime_ns, path.name, path))
        except FileNotFoundError:  # removed meanwhile
            continue
    runs.sort()
    run_files = [(path, _run_files(path)) for _, _, path in runs]
    total = sum(size for _, files in run_files for _, size in files)
    removed: list[Path] = []
    for path, files in run_files:
        if total <= quota_bytes:
            break
        if path.resolve() == keep_resolved:
            continue
        for file, size in files:
            try:
                file.unlink(missing_ok=True)
            except OSError as exc:
                log.warning("could not remove old run log %s: %s", file, exc)
                continue
            total -= size
            removed.append(file)
            log.warning(
                "removed old run log %s (%d bytes): run logs over their quota of %d bytes",
                file,
                size,
                quota_bytes,
            )
    if total > quota_bytes:
        log.warning(
            "run logs in %s take %d bytes, over their quota of %d bytes, and removing "
            "older runs cannot bring them under it",
            directory,
            total,
            quota_bytes,
        )
    return removed


def config_hash(resolved_config_yaml: str) -> str:
    """The sha256 hex digest of the config text's UTF-8 bytes."""
    return hashlib.sha256(resolved_config_yaml.encode("utf-8")).hexdigest()


def _write_atomic(path: Path, text: str) -> None:
    """Write `text` (UTF-8) to a temporary file beside `path`, then move it onto `path`."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_sidecars(log_path: Path, summary: dict, resolved_config_yaml: str) -> tuple[Path, Path]:
    """Write `X.summary.json` (`summary` plus `config_sha256`, indent 2) and `X.config.yaml`
    (`# sha256: <hex>` then the config text) beside the log `X.mcap`, each atomically.

    Returns (summary path, config path). `summary` is not modified.
    """
    digest = config_hash(resolved_config_yaml)
    summary_path, config_path = sidecar_paths(Path(log_path))
    text = json.dumps({**summary, "config_sha256": digest}, indent=2) + "\n"  # before any write
    _write_atomic(summary_path, text)
    _write_atomic(config_path, f"# sha256: {digest}\n{resolved_config_yaml}")
    return summary_path, config_path
