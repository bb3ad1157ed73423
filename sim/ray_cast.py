"""One `mujoco.mj_multiRay` split over two threads: the ray cast is the simulated camera's
costliest step, and MuJoCo releases the GIL while it casts.

The second half of the rays is cast by a worker thread (`THREAD_NAME`: a simulator thread, not
the runtime's) on a copy of the MjData made just before: mj_multiRay works in its data's stack,
so two casts must not share one. The rays are the same and each is cast alone, so the result is
the single call's to the bit (tests/test_depth_camera.py).
"""

from __future__ import annotations

import queue
import threading
import weakref

import mujoco
import numpy as np

THREAD_NAME = "sim-raycast"
_STOP = None


def _work(model: mujoco.MjModel, data: mujoco.MjData, jobs, done) -> None:
    while (job := jobs.get()) is not _STOP:
        try:
            mujoco.mj_multiRay(model, data, *job)
            done.put(None)
        except BaseException as exc:  # handed to the caster's thread, raised there
            done.put(exc)


class SplitRayCast:
    """`cast` is mj_multiRay's (its arguments but the model and the geom normals), the rays'
    second half on a worker thread started at the first cast and stopped with this object."""

    def __init__(self, model: mujoco.MjModel):
        self.model = model
        self._copy = mujoco.MjData(model)
        self._jobs: queue.SimpleQueue = queue.SimpleQueue()
        self._done: queue.SimpleQueue = queue.SimpleQueue()
        self._worker: threading.Thread | None = None

    def cast(
        self,
        data: mujoco.MjData,
        pnt: np.ndarray,
        vec: np.ndarray,
        geomgroup: np.ndarray,
        flg_static: int,
        bodyexclude: int,
        geomid: np.ndarray,
        dist: np.ndarray,
        nray: int,
        cutoff: float,
    ) -> None:
        """Fill geomid (nray,) and dist (nray,) for the rays vec (3 nray,) from pnt (3,)."""
        if self._worker is None:
            self._worker = threading.Thread(
                target=_work,
                args=(self.model, self._copy, self._jobs, self._done),
                name=THREAD_NAME,
                daemon=True,
            )
            self._worker.start()
            weakref.finalize(self, self._jobs.put, _STOP)
        half = nray // 2
        mujoco.mj_copyData(self._copy, self.model, data)
        rest = (geomid[half:], dist[half:], None, nray - half, cutoff)
        self._jobs.put((pnt, vec[3 * half :], geomgroup, flg_static, bodyexclude, *rest))
        try:
            first = (geomid[:half], dist[:half], None, half, cutoff)
            mujoco.mj_multiRay(
                self.model, data, pnt, vec[: 3 * half], geomgroup, flg_static, bodyexclude, *first
            )
        finally:
            failed = self._done.get()  # the worker's half is done either way before we return
        if failed is not None:
            raise failed
