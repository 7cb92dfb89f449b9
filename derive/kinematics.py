"""The earlier path of :mod:`derive.symbolic.kinematics`, kept for users' imports: the same module object."""

import sys

import derive.symbolic.kinematics

sys.modules[__name__] = derive.symbolic.kinematics
