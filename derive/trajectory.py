"""The earlier path of :mod:`derive.studies.trajectory`, kept for users' imports: the same module object."""

import sys

import derive.studies.trajectory

sys.modules[__name__] = derive.studies.trajectory
