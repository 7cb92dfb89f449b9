"""The earlier path of :mod:`derive.studies.optimize`, kept for users' imports: the same module object."""

import sys

import derive.studies.optimize

sys.modules[__name__] = derive.studies.optimize
