"""Stage 5: compiled_functions, the robot's CasADi C compiled, cached and loaded (and its extension)."""

from derive.compiled.functions import CacheError, CompiledKinematics, CompilerError, compiled_functions

__all__ = ["CacheError", "CompiledKinematics", "CompilerError", "compiled_functions"]
