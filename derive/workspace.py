"""The earlier path of :mod:`derive.studies.workspace`, kept for users' imports: the same module object."""

import sys

import derive.studies.workspace

sys.modules[__name__] = derive.studies.workspace
