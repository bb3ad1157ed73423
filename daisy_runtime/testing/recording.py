"""Drivers that record who calls them: the check that only the runtime reads and writes the
hardware (tasks get snapshots, never a driver)."""

from __future__ import annotations

import inspect
import sys
from dataclasses import dataclass

from daisy_runtime.drivers.interface import Driver, DriverSet


@dataclass(frozen=True)
class DriverCall:
    device: str  # the driver's name
    method: str
    caller: str  # the calling module's __name__


def interface_methods(driver: Driver) -> list[str]:
    """The public methods the driver interface declares for this driver's kind (its ABCs in
    drivers/interface.py), properties left out."""
    names: set[str] = set()
    for cls in type(driver).__mro__:
        if cls.__module__ != Driver.__module__:
            continue
        for name, member in vars(cls).items():
            if not name.startswith("_") and inspect.isfunction(member):
                names.add(name)
    return sorted(names)


def record_calls(drivers: DriverSet) -> list[DriverCall]:
    """Wrap every interface method of every driver in `drivers` (in place) so each call is
    appended, with its caller's module, to the returned list; the call itself goes through."""
    calls: list[DriverCall] = []
    for driver in drivers.all():
        for name in interface_methods(driver):
            setattr(driver, name, _recorded(calls, driver.name, name, getattr(driver, name)))
    return calls


def _recorded(calls: list[DriverCall], device: str, method: str, bound):
    def call(*args, **kwargs):
        caller = sys._getframe(1).f_globals.get("__name__", "?")
        calls.append(DriverCall(device, method, caller))
        return bound(*args, **kwargs)

    return call
