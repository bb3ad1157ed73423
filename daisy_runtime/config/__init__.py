from daisy_runtime.config.schema import *  # noqa: F401,F403
from daisy_runtime.config.schema import _placeholder_robot, leg_geometry  # noqa: F401
