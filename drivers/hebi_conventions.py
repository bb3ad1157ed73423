"""The raw enum values of HEBI feedback fields that the driver and the simulated modules use.

hebi-py exposes these fields as integer arrays and publishes no constants for them; the values
here are the ones its feedback docstrings document (tests/test_hebi_conventions.py parses the
installed hebi's docstrings and checks every one). hebi's imitation group reports 0 in every
enum field, which is NOT "all clear": 0 is a pressed M-stop.
"""

from __future__ import annotations

import numpy as np

# mstop_state
MSTOP_TRIGGERED = 0  # the M-stop is pressed
MSTOP_NOT_TRIGGERED = 1

# command_lifetime_state: who may command the module now
LIFETIME_UNLOCKED = 0  # no command lifetime active
LIFETIME_LOCKED_BY_OTHER = 1  # another program (HEBI Scope, the kit's demo service) holds it
LIFETIME_LOCKED_BY_SENDER = 2  # this group holds it

# temperature_state: 0 normal, anything else the module limits its output for heat
TEMPERATURE_NORMAL = 0

# position_limit_state
POSITION_BELOW = 0  # below the lower safety limit: the module drives back inside
POSITION_AT_LOWER = 1
POSITION_INSIDE = 2
POSITION_AT_UPPER = 3
POSITION_ABOVE = 4

# (field, documented name, value) for every value above: what the test checks
DOCUMENTED = (
    ("mstop_state", "Triggered", MSTOP_TRIGGERED),
    ("mstop_state", "NotTriggered", MSTOP_NOT_TRIGGERED),
    ("command_lifetime_state", "Unlocked", LIFETIME_UNLOCKED),
    ("command_lifetime_state", "LockedByOther", LIFETIME_LOCKED_BY_OTHER),
    ("command_lifetime_state", "LockedBySender", LIFETIME_LOCKED_BY_SENDER),
    ("temperature_state", "Normal", TEMPERATURE_NORMAL),
    ("position_limit_state", "Below", POSITION_BELOW),
    ("position_limit_state", "AtLower", POSITION_AT_LOWER),
    ("position_limit_state", "Inside", POSITION_INSIDE),
    ("position_limit_state", "AtUpper", POSITION_AT_UPPER),
    ("position_limit_state", "Above", POSITION_ABOVE),
)

# the kit names the modules leg by leg, base joint first: L1_J1_base, L2_J1_base, ... L6_J1_base
BASE_JOINTS = np.arange(0, 18, 3)
