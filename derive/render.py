"""The earlier path of :mod:`derive.output.render`, kept for users' imports: the same module object."""

import sys

import derive.output.render

sys.modules[__name__] = derive.output.render
