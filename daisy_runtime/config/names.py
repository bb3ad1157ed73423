"""Names the schema accepts whose meaning lives in an algorithm; tests/test_config.py keeps
them equal to the algorithms' tables (the schema imports no algorithm)."""

GAIT_NAMES = ("tripod", "tetrapod", "wave")  # core/gaits.py GAIT_LAGS
# planning/potential_field.py DANGER_FIELDS: the shipped fields, and those registered since
DANGER_FIELD_NAMES: set[str] = {"gradient", "height"}
