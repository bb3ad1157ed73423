"""Names the schema accepts whose meaning lives in an algorithm (the schema imports none):
tests/test_config.py keeps them equal to the algorithms' tables."""

from collections.abc import Callable

GAIT_NAMES = ("tripod", "tetrapod", "wave")  # core/gaits.py GAIT_LAGS
# the danger fields (planning/potential_field.py registers into this very dict); the shipped
# ones are named here too so that a scenario validates before the planner is imported
SHIPPED_DANGER_FIELDS = ("gradient", "height")
DANGER_FIELDS: dict[str, Callable] = {}


def danger_field_names() -> set[str]:
    return set(SHIPPED_DANGER_FIELDS) | set(DANGER_FIELDS)
