"""MuJoCo's messages into Python `logging`, and no `MUJOCO_LOG.TXT` in the working directory.

MuJoCo reports through one log handler. Its default prints to the console, appends every
warning and error to `MUJOCO_LOG.TXT` in the working directory, and exits the process on an
error. `install()` (called once, when `sim/launch.py` is imported, before any model is built):

- warnings go to the `daisy_runtime.sim.mujoco_log` logger (`mujoco.set_mju_user_warning`);
- the default handler's file output is off (`mujoco.MjLogConfig`, MuJoCo 3.10 and later), so
  an error reaching it leaves no file; it still prints the error to stderr before exiting.

Errors inside a call the Python bindings make (`mj_step`, `mj_multiRay`, `mj_forward`, ...) never
reach the default handler: the bindings raise `mujoco.FatalError` in the calling thread, so a
failing physics step is an exception the runtime sees (`run_realtime` re-raises the physics
thread's). Only MuJoCo code run outside the bindings' calls (the passive viewer's render thread,
its `sync`) can still end the process through the default handler.
"""

from __future__ import annotations

import logging

import mujoco

log = logging.getLogger(__name__)

_installed = False


def _on_warning(message: str) -> None:
    """MuJoCo's warning callback (any thread; MuJoCo takes the GIL for it)."""
    log.warning("MuJoCo: %s", message)


def install() -> None:
    """Route MuJoCo's warnings to `log` and turn off its log file; idempotent."""
    global _installed
    if _installed:
        return
    config_type = getattr(mujoco, "MjLogConfig", None)
    if config_type is not None:  # older MuJoCo has no log config: its errors still write the file
        config = config_type.get()
        config.logto_file = False
        config.set()
    mujoco.set_mju_user_warning(_on_warning)
    _installed = True


def installed() -> bool:
    """Whether MuJoCo's warnings go to `log` and its log file is off (as `install` left them)."""
    if mujoco.get_mju_user_warning() is not _on_warning:
        return False
    config_type = getattr(mujoco, "MjLogConfig", None)
    return config_type is None or not config_type.get().logto_file
