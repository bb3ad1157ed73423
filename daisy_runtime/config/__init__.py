"""The configuration: the schema of every YAML file (a leaf: it imports no algorithm) and its
loader. `daisy_runtime.apps.scenarios.load_scenario` adds the checks that need the robot model."""

from daisy_runtime.config.loading import *  # noqa: F401,F403
from daisy_runtime.config.loading import _placeholder_robot  # noqa: F401
from daisy_runtime.config.robot import *  # noqa: F401,F403
from daisy_runtime.config.schema import *  # noqa: F401,F403
