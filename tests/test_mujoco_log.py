"""MuJoCo's messages (sim/mujoco_log.py): warnings into Python logging, no MUJOCO_LOG.TXT in the
working directory, and an error in a physics step an exception, not an exit.

MuJoCo's own `mju_warning` and `mju_error` are called through ctypes where a test needs a
message that bypasses the Python bindings (as the viewer's render thread and `sync` do): the
bindings load the same libmujoco, so these reach the same handlers as the engine's own.
"""

from __future__ import annotations

import ctypes
import logging
import subprocess
import sys
import threading
from pathlib import Path
from types import SimpleNamespace

import mujoco
import pytest

from daisy_runtime.sim import mujoco_log
from daisy_runtime.sim.launch import make_world, run_realtime

LOGGER = "daisy_runtime.sim.mujoco_log"

FREE_BALL = '<mujoco><worldbody><body><freejoint/><geom size=".1"/></body></worldbody></mujoco>'
# two balls on a plane in 2 KB of arena: too little for their contacts' constraints
CROWDED = """<mujoco><size memory="2K"/><worldbody><geom type="plane" size="1 1 .1"/>
<body pos="0 0 .05"><freejoint/><geom size=".1"/></body>
<body pos="0 0 .2"><freejoint/><geom size=".1"/></body></worldbody></mujoco>"""


def _libmujoco() -> ctypes.CDLL:
    libs = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    assert libs, "the mujoco wheel's libmujoco.so is not where the bindings keep it"
    return ctypes.CDLL(str(libs[0]))


def _mujoco_warnings(caplog) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == LOGGER]


def test_importing_the_simulator_installs_the_handlers():
    # test modules import sim/launch.py, as every entry point does
    assert mujoco_log.installed()
    mujoco_log.install()  # again: no change
    assert mujoco_log.installed()
    if hasattr(mujoco, "MjLogConfig"):
        assert not mujoco.MjLogConfig.get().logto_file


@pytest.mark.parametrize(
    ("xml", "bad_qpos", "expected"),
    [
        (FREE_BALL, True, "Nan, Inf or huge value in QPOS"),
        (CROWDED, False, "Insufficient arena memory"),
    ],
)
def test_a_warning_in_a_step_is_logged_and_writes_no_file(
    tmp_path, monkeypatch, caplog, xml, bad_qpos, expected
):
    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    if bad_qpos:
        data.qpos[0] = float("nan")
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        for _ in range(5):
            mujoco.mj_step(model, data)
    assert any(expected in m for m in _mujoco_warnings(caplog)), caplog.text
    assert all(r.levelno == logging.WARNING for r in caplog.records if r.name == LOGGER)
    assert list(tmp_path.iterdir()) == []  # no MUJOCO_LOG.TXT


def test_a_warning_from_outside_the_bindings_is_logged_from_any_thread(
    tmp_path, monkeypatch, caplog
):
    """The viewer's render thread warns from C++ (a full scene buffer): no Python caller."""
    monkeypatch.chdir(tmp_path)
    lib = _libmujoco()
    with caplog.at_level(logging.WARNING, logger=LOGGER):
        lib.mju_warning(b"scene buffer full at %d geoms", ctypes.c_int(10000))
        thread = threading.Thread(target=lib.mju_warning, args=(b"from a thread",))
        thread.start()
        thread.join()
    messages = _mujoco_warnings(caplog)
    assert "MuJoCo: scene buffer full at 10000 geoms" in messages
    assert "MuJoCo: from a thread" in messages
    assert list(tmp_path.iterdir()) == []


def test_an_error_in_a_step_is_an_exception_and_writes_no_file(tmp_path, monkeypatch, flat):
    monkeypatch.chdir(tmp_path)
    model = mujoco.MjModel.from_xml_string(FREE_BALL)
    model.opt.integrator = 99
    with pytest.raises(mujoco.FatalError, match="invalid integrator"):
        mujoco.mj_step(model, mujoco.MjData(model))
    world = make_world(flat, 0, depth_camera=False)
    world.model.opt.integrator = 99
    with pytest.raises(mujoco.FatalError, match="invalid integrator"):
        world.step_to(0.05)
    assert list(tmp_path.iterdir()) == []


class _IdleRuntime:
    """Just enough of a Runtime for run_realtime: started, and running until stopped."""

    def __init__(self):
        self.started = threading.Event()
        self.started.set()
        self.stops: list[str] = []

    def run_realtime(self, duration_s: float, stop_event: threading.Event) -> dict:
        stop_event.wait(duration_s)
        return {}

    def request_stop(self, why: str) -> None:
        self.stops.append(why)


def test_an_error_in_the_real_time_physics_reaches_the_runtime(tmp_path, monkeypatch, flat):
    """The physics thread's MuJoCo error ends the run with an exception in the caller's thread
    (the run stops at once, not at its end), not with a silent exit."""
    monkeypatch.chdir(tmp_path)
    world = make_world(flat, 0, depth_camera=False)
    world.model.opt.integrator = 99

    backend = SimpleNamespace(world=world)  # all run_realtime takes from a SimBackend
    with pytest.raises(RuntimeError, match="physics thread failed") as info:
        run_realtime(_IdleRuntime(), backend, duration_s=30.0)
    assert isinstance(info.value.__cause__, mujoco.FatalError)
    assert list(tmp_path.iterdir()) == []


def test_an_error_outside_the_bindings_exits_with_its_message_and_writes_no_file(tmp_path):
    """MuJoCo's default handler ends the process on an error the bindings do not catch (the
    viewer's sync); it prints the message and, with the handlers installed, writes no file. The
    same error without them writes MUJOCO_LOG.TXT (what this guards against)."""
    lib = [str(p) for p in sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))][:1]
    script = (
        "import ctypes, sys\n"
        "import mujoco\n"
        "if sys.argv[1] == 'installed':\n"
        "    from daisy_runtime.sim import mujoco_log\n"
        "    mujoco_log.install()\n"
        f"ctypes.CDLL({lib[0]!r}).mju_error(b'boom in %s', sys.argv[1].encode())\n"
        "print('not reached')\n"
    )
    for mode in ("installed", "default"):
        cwd = tmp_path / mode
        cwd.mkdir()
        run = subprocess.run(
            [sys.executable, "-c", script, mode],
            cwd=cwd,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert run.returncode == 1 and "not reached" not in run.stdout
        assert f"boom in {mode}" in run.stderr
        assert (cwd / "MUJOCO_LOG.TXT").exists() == (mode == "default"), mode
