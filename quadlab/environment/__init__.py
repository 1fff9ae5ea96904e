"""The environment ``(b, R, O, Pi, ~)`` of the paper's Sec. II.

* :mod:`.definition`: the regions, obstacles and robot, read from YAML and validated;
* :mod:`.fields`: the checks of each field of an environment file;
* :mod:`.generate`: generated cities and random environments.
"""

from quadlab.environment.definition import *  # noqa: F403 (the package is the module's public face)
from quadlab.environment.definition import __all__  # noqa: F401
