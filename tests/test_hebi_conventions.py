"""Every HEBI enum value the driver and the simulated modules use, against the installed hebi.

hebi-py has no public constants for these fields; their docstrings list each value as
":code:`Name` (raw value: :code:`N`)". The values are parsed from there, never from the driver.
"""

from __future__ import annotations

import re

import hebi
import pytest
from hebi._internal.group import GroupFeedback

from daisy_runtime.drivers import hebi_conventions as conv

_VALUE = re.compile(r":code:`(\w+)` \(raw value: :code:`(\d+)`\)")


def documented(field: str) -> dict[str, int]:
    """name -> raw value, as the installed hebi documents the feedback field."""
    doc = getattr(GroupFeedback, field).__doc__ or ""
    values = {name: int(raw) for name, raw in _VALUE.findall(doc)}
    assert values, f"hebi {hebi.__version__}: no enum values documented for {field}"
    return values


@pytest.mark.parametrize(("field", "name", "value"), conv.DOCUMENTED)
def test_each_value_is_the_one_hebi_documents(field, name, value):
    assert documented(field)[name] == value


def test_the_docstrings_parse_as_the_facts_file_says():
    # an independent read of the same docstrings: the parser itself finds what HEBI wrote
    assert documented("mstop_state") == {"Triggered": 0, "NotTriggered": 1}
    assert documented("command_lifetime_state") == {
        "Unlocked": 0,
        "LockedByOther": 1,
        "LockedBySender": 2,
    }
    assert documented("temperature_state")["Normal"] == 0


def test_the_simulated_modules_report_only_documented_values():
    from daisy_runtime.sim.hebi_group import SimFeedbackState

    state = SimFeedbackState.nominal(18)
    for field in (
        "mstop_state",
        "command_lifetime_state",
        "temperature_state",
        "position_limit_state",
    ):
        allowed = set(documented(field).values())
        assert set(getattr(state, field).tolist()) <= allowed, field


def test_the_imitation_group_reports_a_pressed_mstop():
    # why the imitation group is no oracle for these fields: 0 in every enum field
    group = hebi.util.create_imitation_group(3)
    fbk = group.get_next_feedback()
    assert (fbk.mstop_state == conv.MSTOP_TRIGGERED).all()
