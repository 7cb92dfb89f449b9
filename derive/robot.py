"""The earlier path of :mod:`derive.model.robot`, kept for users' imports: the same module object."""

import sys

import derive.model.robot

sys.modules[__name__] = derive.model.robot
