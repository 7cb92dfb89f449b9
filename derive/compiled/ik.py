"""Compiled closed-form inverse kinematics: the CasADi module's function in C, called like NumPy's.

:func:`add_inverse_kinematics` writes, into the compiled library's code generator, a dense
``inverse_kinematics`` (inputs: the pose as its 16 entries in C order, and for a 7-joint arm
the free joint's value; result: (IK_SOLUTIONS, DOF) in C order) and its ``map<n>_`` batches;
:func:`compiled_inverse_kinematics` loads them as a function with the NumPy module's
signature, ``inverse_kinematics(pose[, free], out=None)``. Each thread calls through buffers
of its own, as :mod:`derive.compiled.routine` does. The library's C starts with
:data:`ATAN2_PRELUDE` (a faster ``atan2``).
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import casadi
import numpy as np
from numpy.typing import ArrayLike

from derive.compiled.routine import MAP_SIZES, checked_out, mapped_rows, refuse_subclass

NAME = "inverse_kinematics"
_FLOAT64 = np.dtype(np.float64)

# C put before the CasADi source of a library with an inverse_kinematics (after Python.h, when
# it is an extension): its atan2 calls go to a rational approximation within 2 ulp of libm's
# (checked on 2·10⁷ random pairs) and about 2.5 times faster; glibc's atan2, correctly
# rounded, was two thirds of a UR5 solution's time. Zeros, infinities and NaN go to libm.
ATAN2_PRELUDE = r"""
/* ---- derive/compiled/ik.py: a faster atan2 for the closed-form inverse kinematics ---- */
#include <math.h>
/* atan2 to within a few ulp, several times faster than glibc's correctly rounded one:
   Cephes' atan (rational approximation on |t| <= 0.66, t -> (t - 1)/(t + 1) above) of
   min(|x|, |y|) / max(|x|, |y|), then the octant. Zeros, infinities and NaN: libm's atan2. */
static inline double derive_fast_atan2(double y, double x) {
    double ax = fabs(x), ay = fabs(y);
    double big = ax > ay ? ax : ay, small = ax > ay ? ay : ax;
    if (!(big > 0.0) || !(big < 1e300) || small != small) return atan2(y, x);
    double t = small / big, base = 0.0, more = 0.0;
    if (t > 0.66) { base = 7.85398163397448278999e-1; more = 3.061616997868382943065e-17;
                    t = (t - 1.0) / (t + 1.0); }
    double z = t * t;
    double p = (((-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z
                 - 7.500855792314704667340e1) * z - 1.228866684490136173410e2) * z
                 - 6.485021904942025371773e1;
    double q = ((((z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2) * z
                 + 4.328810604912902668951e2) * z + 4.853903996359136964868e2) * z
                 + 1.945506571482613964425e2;
    double r = base + ((t + t * (z * p / q)) + more);
    if (ay > ax) r = (1.57079632679489655800e0 - r) + 6.123233995736765886130e-17;
    if (x < 0.0) r = (3.14159265358979311600e0 - r) + 1.224646799147353177226e-16;
    return copysign(r, y);
}
#define atan2 derive_fast_atan2
"""


def add_inverse_kinematics(generator: casadi.CodeGenerator, module: ModuleType) -> bool:
    """Add the dense and mapped ``inverse_kinematics`` of the CasADi ``module`` to
    ``generator``; False (nothing added) for a robot without a closed form."""
    function = getattr(module, NAME, None)
    if function is None:
        return False
    entries = casadi.SX.sym("pose", 16)
    inputs = [entries, *(casadi.SX.sym("free") for _ in range(function.n_in() - 1))]
    # 16 entries in C order are the columns of the transpose, as CasADi stores a matrix.
    (solutions,) = function.call([casadi.reshape(entries, 4, 4).T, *inputs[1:]])
    dense = casadi.densify(solutions.T)  # column-major: the rows one after the other
    single = casadi.Function(NAME, inputs, [dense], function.name_in(), ["solutions"])
    generator.add(single)
    for size in MAP_SIZES:
        generator.add(single.map(size, "serial"))  # named map<size>_inverse_kinematics
    return True


class _Buffers:
    """One thread's buffers: ``pose`` (4, 4), ``free`` (1,), ``output`` (S, DOF) of the single
    Function, and per mapped size ``(n, buffer, trigger)``."""

    __slots__ = ("_buffer", "free", "maps", "output", "pose", "trigger")

    def __init__(self, single: casadi.Function, maps: list[tuple[int, casadi.Function]],
                 shape: tuple[int, int]) -> None:
        self.pose, self.free, self.output = np.zeros((4, 4)), np.zeros(1), np.zeros(shape)
        self._buffer, self.trigger = single.buffer()
        self._buffer.set_arg(0, memoryview(self.pose))
        if single.n_in() == 2:
            self._buffer.set_arg(1, memoryview(self.free))
        self._buffer.set_res(0, memoryview(self.output))
        self.maps = [(size, *function.buffer()) for size, function in maps]


class CompiledInverseKinematics:
    """``inverse_kinematics`` of a compiled library (see the module docstring).

    Attributes:
        solutions: IK_SOLUTIONS, the rows of a result.
        dof: DOF, its columns.
        has_free: whether the function takes the free joint's value.
    """

    def __init__(self, library: str | Path) -> None:
        """``library``: the checked path to hand to ``casadi.external``; RuntimeError when it
        holds no ``inverse_kinematics``."""
        self._single = casadi.external(NAME, str(library))
        self.dof, self.solutions = self._single.size_out(0)
        self.has_free = self._single.n_in() == 2
        self._maps = [(size, casadi.external(f"map{size}_{NAME}", str(library)))
                      for size in MAP_SIZES]
        self._local = threading.local()

    def buffers(self) -> _Buffers:
        """The calling thread's buffers, made on its first call."""
        try:
            return self._local.buffers
        except AttributeError:
            self._local.buffers = _Buffers(self._single, self._maps, (self.solutions, self.dof))
            return self._local.buffers

    def entry_point(self) -> Callable[..., np.ndarray]:
        """``inverse_kinematics(pose[, free], out=None)``, as the NumPy module's: a single
        (4, 4) float64 pose (and a number) without ``out`` goes straight to the buffers."""
        local, buffers, evaluate, ndarray, double = (self._local, self.buffers, self.evaluate,
                                                     np.ndarray, _FLOAT64)
        if self.has_free:
            def call(pose: ArrayLike, free: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                if (out is None and type(pose) is ndarray and pose.dtype is double
                        and pose.shape == (4, 4) and type(free) is float):
                    mine = local.__dict__.get("buffers") or buffers()
                    mine.pose[...] = pose
                    mine.free[0] = free
                    mine.trigger()
                    return mine.output.copy()
                return evaluate(pose, free, out)
        else:
            def call(pose: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                if out is None and type(pose) is ndarray and pose.dtype is double and pose.shape == (4, 4):
                    mine = local.__dict__.get("buffers") or buffers()
                    mine.pose[...] = pose
                    mine.trigger()
                    return mine.output.copy()
                return evaluate(pose, None, out)

        call.__name__ = call.__qualname__ = NAME
        call.__doc__ = (f"{NAME}(pose{', free' if self.has_free else ''}, out=None): compiled; "
                        f"result (..., {self.solutions}, {self.dof}), NaN rows where a branch "
                        "is not real (see the NumPy module's inverse_kinematics).")
        return call

    def evaluate(self, pose: ArrayLike, free: ArrayLike | None, out: np.ndarray | None
                 ) -> np.ndarray:
        """Any call: ``pose`` (..., 4, 4) or (..., 3, 4), ``free`` () or (...) broadcast
        with it (None without a free joint), ``out`` the result's place or None."""
        refuse_subclass("pose", pose)
        poses = np.asarray(pose)
        if poses.dtype.kind not in "iuf":
            raise TypeError(f"pose must be a real numeric array, got dtype {poses.dtype}")
        if poses.ndim < 2 or poses.shape[-2:] not in ((4, 4), (3, 4)):
            raise ValueError("pose must have shape (4, 4) or (..., 4, 4) (or (..., 3, 4)), got "
                             f"{poses.shape}")
        poses = poses.astype(np.float64, copy=False)
        if poses.shape[-2] == 3:  # the last row is not read
            poses = np.concatenate([poses, np.zeros((*poses.shape[:-2], 1, 4))], axis=-2)
        values = None
        batch = poses.shape[:-2]
        if self.has_free:
            refuse_subclass("free", free)
            values = np.asarray(free)
            if values.dtype.kind not in "iuf":
                raise TypeError(f"free must be real numbers, got dtype {values.dtype}")
            values = values.astype(np.float64, copy=False)
            batch = np.broadcast_shapes(batch, values.shape)
        shape = (*batch, self.solutions, self.dof)
        out = np.empty(shape) if out is None else checked_out(out, shape)
        flat_pose = np.ascontiguousarray(np.broadcast_to(poses, (*batch, 4, 4)).reshape(-1, 4, 4))
        flat = [flat_pose.copy() if np.may_share_memory(flat_pose, out) else flat_pose]
        if values is not None:
            flat_free = np.ascontiguousarray(np.broadcast_to(values, batch).reshape(-1))
            flat.append(flat_free.copy() if np.may_share_memory(flat_free, out) else flat_free)
        self._evaluate_rows(flat, out.reshape(-1, self.solutions, self.dof))
        return out

    def _evaluate_rows(self, flat: list[np.ndarray], flat_out: np.ndarray) -> None:
        """Poses (n, 4, 4) (and values (n,)) of ``flat`` into ``flat_out`` (n, S, DOF)."""
        mine = self.buffers()
        for row in range(mapped_rows(mine.maps, flat, flat_out), len(flat_out)):
            mine.pose[...] = flat[0][row]
            if len(flat) == 2:
                mine.free[0] = flat[1][row]
            mine.trigger()
            flat_out[row] = mine.output


def compiled_inverse_kinematics(library: str | Path) -> Callable[..., np.ndarray] | None:
    """The library's ``inverse_kinematics`` as a function, or None when it has none (a robot
    without a closed form)."""
    try:
        return CompiledInverseKinematics(library).entry_point()
    except RuntimeError:
        return None
