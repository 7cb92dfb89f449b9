"""Stage 5: compiled_functions, the robot's CasADi C compiled, cached and loaded (and its extension)."""

from derive.compiled.cache import CacheError, CompilerError
from derive.compiled.functions import (
    CompiledKinematics,
    compile_casadi_c,
    compiled_functions,
    load_compiled,
)

__all__ = ["CacheError", "CompiledKinematics", "CompilerError", "compile_casadi_c",
           "compiled_functions", "load_compiled"]
