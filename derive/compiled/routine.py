"""One compiled routine as a function called like the NumPy module's, safe from any thread.

A :class:`CompiledRoutine` holds the CasADi ``Function`` of one configuration (``name``) and
its mapped batches (``map<n>_name``), loaded once; every thread that calls it gets its own
buffers (:class:`ThreadBuffers`, in a ``threading.local``, made on the thread's first call
and freed with the thread), so calls from several threads at once neither share memory nor
wait for each other (CasADi releases the GIL while it evaluates, so batches in different
threads run in parallel). A per-thread lookup cost less than a lock around shared buffers:
see ``benchmarks/compiled_threads.py``.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import casadi
import numpy as np
from numpy.typing import ArrayLike

# Configurations per call of the mapped Functions, largest first: a batch takes at most three
# calls of each (and three single calls), so its Python overhead stays a few calls' worth
# for any K and the cost per row falls with K (1000 rows took 31 maps of 32 and 8 single
# calls with (1024, 32); now 3 of 256, 3 of 64, 2 of 16 and 2 of 4).
MAP_SIZES = (1024, 256, 64, 16, 4)
_FLOAT64 = np.dtype(np.float64)


class ThreadBuffers:
    """One thread's buffers of a routine: ``inputs``, one (DOF,) float64 array per joint
    argument, and ``output``, the (*shape) float64 result (a scalar's one entry as a 0-d
    view), which :attr:`trigger` evaluates the single Function on; and ``maps``, per mapped
    size n (largest first), ``(n, buffer, trigger)`` of the Function of n configurations,
    whose arguments and result the caller points at (n, DOF) and (n, *shape) arrays."""

    __slots__ = ("_buffer", "inputs", "maps", "output", "trigger")

    def __init__(self, single: casadi.Function, maps: Sequence[tuple[int, casadi.Function]],
                 dof: int, shape: tuple[int, ...]) -> None:
        self.inputs = tuple(np.zeros(dof) for _ in range(single.n_in()))
        storage = np.zeros(shape or (1,))
        self.output = storage.reshape(shape)
        self._buffer, self.trigger = single.buffer()
        for index, array in enumerate(self.inputs):
            self._buffer.set_arg(index, memoryview(array))
        self._buffer.set_res(0, memoryview(storage))
        self.maps = [(size, *function.buffer()) for size, function in maps]


class CompiledRoutine:
    """One routine of the compiled library and the general call.

    :meth:`evaluate` takes the routine's joint arrays (``q``, and ``qd`` for ``twist``),
    each of shape (DOF,), (DOF, 1) (one configuration, as the NumPy module takes a
    ``casadi.DM``) or (..., DOF), broadcast together, and an optional ``out`` (C-contiguous
    float64, the result's shape), and returns (..., *shape) float64. :meth:`entry_point`
    wraps it in a plain function with a lean path for the common single call. Safe to call
    from several threads at once: each thread has its own buffers.
    """

    def __init__(self, library: str | Path, name: str, dof: int, shape: tuple[int, ...]) -> None:
        """``library``: the path to hand to ``casadi.external`` (already checked; only
        read here)."""
        self.name, self.dof, self.shape = name, dof, shape
        self._single = casadi.external(name, str(library))
        self.argument_names = tuple(self._single.name_in())
        self._maps = [(size, casadi.external(f"map{size}_{name}", str(library)))
                      for size in MAP_SIZES]
        self._local = threading.local()

    def buffers(self) -> ThreadBuffers:
        """The calling thread's buffers, made on its first call."""
        try:
            return self._local.buffers
        except AttributeError:
            self._local.buffers = ThreadBuffers(self._single, self._maps, self.dof, self.shape)
            return self._local.buffers

    def entry_point(self) -> Callable[..., np.ndarray]:
        """The routine as a function ``(q[, qd[, qdd or tau]], out=None) -> array``, like the
        NumPy module's.

        A single configuration given as float64 arrays of shape (DOF,) without ``out`` goes
        straight to the thread's buffers (about 0.5 µs from Python); anything else to
        :meth:`evaluate`.
        """
        evaluate, shape, local, buffers = self.evaluate, (self.dof,), self._local, self.buffers
        ndarray, double = np.ndarray, _FLOAT64
        # One closure per arity: every check inline, so a single call costs little more
        # than the C. Exactly ndarray: subclasses (masked arrays, matrices) take the
        # checked path of evaluate.
        if len(self.argument_names) == 1:
            def call(q: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                if (out is None and type(q) is ndarray and q.dtype is double and q.shape == shape):
                    mine = local.__dict__.get("buffers") or buffers()
                    mine.inputs[0][...] = q
                    mine.trigger()
                    return mine.output.copy()
                return evaluate((q,), out)
        elif len(self.argument_names) == 2:
            def call(q: ArrayLike, qd: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                if (out is None and type(q) is ndarray and type(qd) is ndarray
                        and q.dtype is double and qd.dtype is double
                        and q.shape == shape and qd.shape == shape):
                    mine = local.__dict__.get("buffers") or buffers()
                    buffer_0, buffer_1 = mine.inputs
                    buffer_0[...] = q
                    buffer_1[...] = qd
                    mine.trigger()
                    return mine.output.copy()
                return evaluate((q, qd), out)
        elif len(self.argument_names) > 3:  # inverse_dynamics_smooth's epsilon: no fast path
            def call(*arrays: ArrayLike, out: np.ndarray | None = None) -> np.ndarray:
                return evaluate(arrays, out)
        else:
            def call(q: ArrayLike, qd: ArrayLike, third: ArrayLike,
                     out: np.ndarray | None = None) -> np.ndarray:
                if (out is None and type(q) is ndarray and type(qd) is ndarray
                        and type(third) is ndarray and q.dtype is double and qd.dtype is double
                        and third.dtype is double and q.shape == shape and qd.shape == shape
                        and third.shape == shape):
                    mine = local.__dict__.get("buffers") or buffers()
                    buffer_0, buffer_1, buffer_2 = mine.inputs
                    buffer_0[...] = q
                    buffer_1[...] = qd
                    buffer_2[...] = third
                    mine.trigger()
                    return mine.output.copy()
                return evaluate((q, qd, third), out)

        call.__name__ = call.__qualname__ = self.name
        call.__doc__ = (f"{self.name}({', '.join(self.argument_names)}, out=None): compiled; "
                        f"result (..., {', '.join(map(str, self.shape))}).")
        return call

    def evaluate(self, arguments: Sequence[ArrayLike], out: np.ndarray | None) -> np.ndarray:
        """Any call: arguments checked and broadcast, one configuration or a batch."""
        if len(arguments) != len(self.argument_names):
            raise TypeError(f"{self.name} takes {len(self.argument_names)} joint arrays "
                            f"({', '.join(self.argument_names)}), got {len(arguments)}")
        arrays = [self._joint_array(name, value)
                  for name, value in zip(self.argument_names, arguments, strict=True)]
        leading = [array.shape[:-1] for array in arrays]
        batch = leading[0] if leading.count(leading[0]) == len(leading) else np.broadcast_shapes(*leading)
        mine = self.buffers()
        if not batch:
            for buffer, array in zip(mine.inputs, arrays, strict=True):
                buffer[...] = array
            mine.trigger()
            if out is None:
                return mine.output.copy()
            checked_out(out, self.shape)[...] = mine.output
            return out
        if out is None:
            out = np.empty(batch + self.shape)
        checked_out(out, batch + self.shape)
        # broadcast_to costs microseconds: only for an argument that needs it
        flat = [np.ascontiguousarray((a if a.shape[:-1] == batch
                                      else np.broadcast_to(a, (*batch, self.dof))).reshape(-1, self.dof))
                for a in arrays]
        # An input that overlaps out (a view of it) is copied first: out is written block by
        # block while the inputs are still being read.
        flat = [array.copy() if np.may_share_memory(array, out) else array for array in flat]
        self._evaluate_batch(mine, flat, out.reshape(-1, *self.shape))
        return out

    @staticmethod
    def _evaluate_batch(mine: ThreadBuffers, flat: list[np.ndarray], flat_out: np.ndarray) -> None:
        """Rows of ``flat`` (each (n, DOF), C order) into ``flat_out`` (n, *shape), with the
        thread's buffers ``mine``."""
        for row in range(mapped_rows(mine.maps, flat, flat_out), len(flat_out)):
            for buffer, array in zip(mine.inputs, flat, strict=True):
                buffer[...] = array[row]
            mine.trigger()
            flat_out[row] = mine.output

    def _joint_array(self, name: str, value: ArrayLike) -> np.ndarray:
        """``value`` as float64 (DOF,) or (..., DOF), as the NumPy module takes it: a
        (DOF, 1) column is one configuration; a masked array or a numpy.matrix is refused."""
        refuse_subclass(name, value)
        array = np.asarray(value)
        if array.shape == (self.dof, 1) and self.dof > 1:
            array = array[:, 0]  # a column, such as a casadi.DM: one configuration
        if array.dtype.kind not in "iuf":
            raise TypeError(f"{name} must be a real numeric array, got dtype {array.dtype}")
        if array.ndim == 0 or array.shape[-1] != self.dof:
            raise ValueError(f"{name} must have shape ({self.dof},) or (..., {self.dof}), "
                             f"got {array.shape}")
        return array.astype(np.float64, copy=False)



def checked_out(out: Any, shape: tuple[int, ...]) -> np.ndarray:
    """``out`` when it is a C-contiguous, writeable float64 ndarray of ``shape``; else the
    TypeError or ValueError the NumPy module raises for it."""
    if isinstance(out, np.matrix | np.ma.MaskedArray):
        raise TypeError("out must be a float64 numpy.ndarray, not a "
                        f"{type(out).__module__}.{type(out).__name__}")
    if not isinstance(out, np.ndarray) or out.dtype != np.float64:
        kind = f"dtype {out.dtype}" if isinstance(out, np.ndarray) else type(out).__name__
        raise TypeError(f"out must be a float64 numpy.ndarray, got {kind}")
    if out.shape != shape:
        raise ValueError(f"out must have shape {shape}, got {out.shape}")
    if not (out.flags.c_contiguous and out.flags.writeable):
        raise ValueError("out must be C-contiguous and writeable")
    return out


def refuse_subclass(name: str, value: ArrayLike) -> None:
    """TypeError for a masked array (whose mask would be ignored) or a numpy.matrix (which
    the NumPy module refuses too), as the NumPy module words it."""
    if isinstance(value, np.ma.MaskedArray):
        raise TypeError(f"{name} is a masked array, whose mask would be ignored; pass "
                        f"{name}.filled(numpy.nan) or numpy.asarray({name}) to say what "
                        "the masked entries are")
    if isinstance(value, np.matrix):
        raise TypeError(f"{name} is a numpy.matrix, which the functions do not take (its "
                        f"rows are 2-D); pass numpy.asarray({name})")


def mapped_rows(maps: Sequence[tuple[int, Any, Callable[[], None]]], flat: Sequence[np.ndarray],
                flat_out: np.ndarray) -> int:
    """Evaluate the leading rows of ``flat`` (inputs, each (n, ...), C order) into
    ``flat_out`` (n, ...) through the mapped Functions ``maps`` ((size, buffer, trigger),
    largest first, as many full maps of each size as fit); returns the number of rows done,
    the rest being left to single calls."""
    count, start = len(flat_out), 0
    for size, buffer, trigger in maps:
        while count - start >= size:
            stop = start + size
            for index, array in enumerate(flat):
                buffer.set_arg(index, memoryview(array[start:stop]))
            buffer.set_res(0, memoryview(flat_out[start:stop]))
            trigger()
            start = stop
    return start
