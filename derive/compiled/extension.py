"""The fastest single call: a small CPython extension around the CasADi-generated C.

:func:`derive.compiled.functions.compiled_functions` compiles the robot's CasADi C into one shared
library; when the Python and NumPy headers are there (:func:`compile_flags`), that library is
also a CPython extension module (:func:`wrapper_source` is appended to the C), and
:func:`attach` puts its functions in place of the Python entry points. Each one is called
like the NumPy module's function of the same name — ``jacobian(q, out=None)``,
``twist(q, qd, out=None)``, … — and does in C only the common case: every joint array exactly
a ``numpy.ndarray`` of native float64, 1-D of length DOF, aligned and C-contiguous, and
``out`` absent, ``None`` or exactly an ndarray of native float64 of the result's shape,
C-contiguous, aligned, writeable and not overlapping any input. The result is (*shape)
float64 (a new array, or ``out``). Every other call (lists, other dtypes, batches, wrong
shapes, masked arrays, matrices, overlaps, keywords other than ``out``) is passed unchanged
to the Python entry point, which checks it and raises the same errors as before.
A closed-form ``inverse_kinematics(pose[, free], out=None)`` is taken likewise when ``pose`` is
such an ndarray of shape (4, 4), ``free`` (a 7-joint arm's) exactly a Python float and
``out`` absent, ``None`` or a plain (IK_SOLUTIONS, DOF) array (:data:`INVERSE_KINEMATICS`).

Threads: each call keeps its argument and result pointers on its own stack; the only state
shared between calls is each function's static work buffer (shared by every object of the
robot), used only inside the CasADi call, which runs entire with the GIL held and no Python
code in it, so calls from several threads take turns on it (a free-threaded interpreter
turns the GIL on for this module, which does not declare itself free of it). The calls
passed on go to the object's Python entry points, which give every thread buffers of its
own (:mod:`derive.compiled.routine`): one object may be shared by threads.

Without a compiler's view of ``Python.h`` or NumPy's headers, :func:`compile_flags` is None,
the library is built as before and the Python entry points stay (about 0.5 µs per call
instead of about 0.15 µs).
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import sys
import sysconfig
from collections.abc import Callable, Collection, Mapping, Sequence
from pathlib import Path
from types import ModuleType
from typing import Any

import numpy as np

PREFIX = "derive_extension_"  # module name: PREFIX + robot name (a checked identifier)
INVERSE_KINEMATICS = "inverse_kinematics"  # the CasADi Function of derive.compiled.ik


def compile_flags() -> tuple[str, ...] | None:
    """Extra compiler flags for the extension (the Python and NumPy include folders), or
    None when either header is missing (then no extension is built)."""
    python_include = Path(sysconfig.get_paths()["include"])
    numpy_include = Path(np.get_include())
    if not (python_include / "Python.h").is_file():
        return None
    if not (numpy_include / "numpy" / "arrayobject.h").is_file():
        return None
    return (f"-I{python_include}", f"-I{numpy_include}")


def cache_tag() -> str:
    """What the extension's binary depends on besides the C: interpreter and NumPy ABI."""
    return f"{sys.implementation.cache_tag} numpy {np.__version__} extension {compile_flags() is not None}"


def module_name(robot_name: str) -> str:
    return PREFIX + robot_name


def wrapper_source(robot_name: str, shapes: Mapping[str, tuple[int, ...]],
                   inverse_kinematics: bool = False,
                   matrices: Collection[str] = ()) -> tuple[str, str]:
    """``(head, tail)``: C to put before and after the CasADi source.

    Args:
        robot_name: the robot's name (``[a-z][a-z0-9_]*``, checked by the loader), which
            names the module.
        shapes: per function name, the shape of its result; the CasADi source must define
            ``name`` (inputs of DOF entries each, the result written densely in C order) and
            its ``name_work``, ``name_n_in`` and ``name_sparsity_in``.
        inverse_kinematics: whether the source also defines :data:`INVERSE_KINEMATICS`
            (:func:`derive.compiled.ik.add_inverse_kinematics`: the pose's 16 entries in C
            order and maybe one value in, (IK_SOLUTIONS, DOF) in C order out), routine
            ``len(shapes)`` of :func:`attach`.
        matrices: the names in ``shapes`` whose result, of shape (n, rows, columns), is
            returned as a tuple of n (rows, columns) arrays (``out``: a tuple of n arrays),
            as the dynamics' derivatives are.
    """
    head = "#define PY_SSIZE_T_CLEAN\n#include <Python.h>\n"
    parts = [_TAIL_HEADER]
    for name, shape in shapes.items():
        dims = ", ".join(str(size) for size in shape) or "0"
        template = _MATRICES if name in matrices else _ROUTINE
        parts.append(template.format(name=name, ndim=len(shape), dims=dims))
    names = [*shapes, *([INVERSE_KINEMATICS] if inverse_kinematics else [])]
    if inverse_kinematics:
        parts.append(_INVERSE_KINEMATICS.format(name=INVERSE_KINEMATICS))
    table = ", ".join(f"&def_{name}" for name in names)
    setup = "\n".join(f"    if (setup_{name}() != 0) return NULL;" for name in names)
    parts.append(_MODULE.format(module=module_name(robot_name), count=len(names),
                                table=table, setup=setup))
    return head, "\n".join(parts)


def attach(target: Any, library: str | Path, robot_name: str,
           names: Sequence[str]) -> ModuleType | None:
    """Load ``library`` as the extension and set its functions as attributes of ``target``.

    The Python functions ``getattr(target, name)`` become the fallbacks of the C ones.
    Returns the module, or None when ``library`` holds no extension (built without headers).
    ``library`` is the path to hand to the loader, already checked by the caller.
    """
    name = module_name(robot_name)
    loader = importlib.machinery.ExtensionFileLoader(name, str(library))
    spec = importlib.util.spec_from_file_location(name, str(library), loader=loader)
    assert spec is not None
    try:
        module = importlib.util.module_from_spec(spec)
    except ImportError:  # no PyInit_<name>: a library built without the headers
        return None
    # Each object gets its own C functions, bound to its own Python entry points (the
    # library's statics are shared by every object of the robot; the fallbacks are not).
    for index, routine in enumerate(names):
        fallback: Callable[..., np.ndarray] = getattr(target, routine)
        setattr(target, routine, module._bind(index, fallback))
    return module


_TAIL_HEADER = r"""
/* ---- CPython extension: fast single calls (derive/compiled/extension.py) ---- */
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>
#include <string.h>

/* A joint array the C may read directly: exactly ndarray, native float64, 1-D of dof,
   aligned and C-contiguous. */
static int plain_input(PyObject *value, npy_intp dof) {
    if (!PyArray_CheckExact(value)) return 0;
    PyArrayObject *array = (PyArrayObject *)value;
    return PyArray_TYPE(array) == NPY_DOUBLE && PyArray_ISNOTSWAPPED(array)
        && PyArray_NDIM(array) == 1 && PyArray_DIM(array, 0) == dof
        && PyArray_ISCARRAY_RO(array);
}

/* An out the C may write directly: exactly ndarray, native float64, the result's shape,
   aligned, C-contiguous and writeable. */
static int plain_output(PyObject *value, int ndim, const npy_intp *dims) {
    if (!PyArray_CheckExact(value)) return 0;
    PyArrayObject *array = (PyArrayObject *)value;
    if (PyArray_TYPE(array) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(array)
        || PyArray_NDIM(array) != ndim || !PyArray_ISCARRAY(array)) return 0;
    for (int axis = 0; axis < ndim; ++axis)
        if (PyArray_DIM(array, axis) != dims[axis]) return 0;
    return 1;
}

static int overlaps(PyObject *a, PyObject *b) {
    const char *a0 = PyArray_BYTES((PyArrayObject *)a), *b0 = PyArray_BYTES((PyArrayObject *)b);
    const char *a1 = a0 + PyArray_NBYTES((PyArrayObject *)a);
    const char *b1 = b0 + PyArray_NBYTES((PyArrayObject *)b);
    return a0 < b1 && b0 < a1;
}

/* Every call the C does not take goes to the Python entry point the function is bound to
   (its self: see _bind), unchanged. */
static PyObject *fall_back(PyObject *fallback, PyObject *const *args, size_t nargsf,
                           PyObject *kwnames) {
    return PyObject_Vectorcall(fallback, args, nargsf, kwnames);
}

typedef int (*work_sizes)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);

/* A routine's work vectors, as its _work function sizes them: 0, or -1 with an exception. */
static int allocate_work(work_sizes sizes, const char *name, casadi_int **iw, casadi_real **w) {
    casadi_int sz_arg = 0, sz_res = 0, sz_iw = 0, sz_w = 0;
    if (sizes(&sz_arg, &sz_res, &sz_iw, &sz_w) != 0 || sz_arg > 64 || sz_res > 64) {
        PyErr_Format(PyExc_RuntimeError, "derive extension: %s has unexpected work sizes", name);
        return -1;
    }
    *iw = (casadi_int *)PyMem_Calloc((size_t)sz_iw + 1, sizeof(casadi_int));
    *w = (casadi_real *)PyMem_Calloc((size_t)sz_w + 1, sizeof(casadi_real));
    if (*iw == NULL || *w == NULL) { PyErr_NoMemory(); return -1; }
    return 0;
}

/* Whether the C takes a call of joint arrays: exactly ``arity`` plain inputs of ``dof``
   (their data into arg) and at most the keyword out (into *out; NULL for None or none). */
static int plain_call(PyObject *const *args, size_t nargsf, PyObject *kwnames,
                      Py_ssize_t arity, npy_intp dof, const casadi_real **arg, PyObject **out) {
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    *out = NULL;
    if (nargs != arity) return 0;
    if (kwnames != NULL && PyTuple_GET_SIZE(kwnames) > 0) {
        if (PyTuple_GET_SIZE(kwnames) != 1
            || PyUnicode_CompareWithASCIIString(PyTuple_GET_ITEM(kwnames, 0), "out") != 0)
            return 0;
        *out = args[nargs] == Py_None ? NULL : args[nargs];
    }
    for (Py_ssize_t i = 0; i < nargs; ++i) {
        if (!plain_input(args[i], dof)) return 0;
        arg[i] = (const casadi_real *)PyArray_DATA((PyArrayObject *)args[i]);
    }
    return 1;
}
"""

_ROUTINE = r"""
static const npy_intp dims_{name}[] = {{{dims}}};
/* Work of the CasADi call, used only inside it (under the GIL): see the module docstring. */
static casadi_int *iw_{name} = NULL;
static casadi_real *w_{name} = NULL;
static npy_intp dof_{name} = 0;
static Py_ssize_t arity_{name} = 0;

static int setup_{name}(void) {{
    if (w_{name} != NULL) return 0;  /* the library loaded again under another name */
    if (allocate_work({name}_work, "{name}", &iw_{name}, &w_{name}) != 0) return -1;
    dof_{name} = (npy_intp){name}_sparsity_in(0)[0];
    arity_{name} = (Py_ssize_t){name}_n_in();
    return 0;
}}

static PyObject *call_{name}(PyObject *self, PyObject *const *args, size_t nargsf,
                             PyObject *kwnames);
static PyMethodDef def_{name} = {{"{name}", (PyCFunction)(void (*)(void))call_{name},
                                  METH_FASTCALL | METH_KEYWORDS, NULL}};

static PyObject *call_{name}(PyObject *self, PyObject *const *args, size_t nargsf,
                             PyObject *kwnames) {{
    PyObject *out;
    const casadi_real *arg[64] = {{NULL}};  /* this call's own: only the work is shared */
    casadi_real *res[64] = {{NULL}};
    if (!plain_call(args, nargsf, kwnames, arity_{name}, dof_{name}, arg, &out))
        return fall_back(self, args, nargsf, kwnames);
    for (Py_ssize_t i = 0; out != NULL && PyArray_CheckExact(out) && i < arity_{name}; ++i)
        if (overlaps(args[i], out)) return fall_back(self, args, nargsf, kwnames);
    PyObject *result;
    if (out != NULL) {{
        if (!plain_output(out, {ndim}, dims_{name})) return fall_back(self, args, nargsf, kwnames);
        Py_INCREF(out);
        result = out;
    }} else {{
        result = PyArray_SimpleNew({ndim}, (npy_intp *)dims_{name}, NPY_DOUBLE);
        if (result == NULL) return NULL;
    }}
    res[0] = (casadi_real *)PyArray_DATA((PyArrayObject *)result);
    if ({name}(arg, res, iw_{name}, w_{name}, 0) != 0) {{
        Py_DECREF(result);
        PyErr_SetString(PyExc_RuntimeError, "derive extension: {name} failed");
        return NULL;
    }}
    return result;
}}
"""

_MATRICES = r"""
/* {name}: the (n, rows, columns) result as a tuple of n fresh (rows, columns) arrays, or
   written into out, a tuple of n plain arrays of that shape. */
static const npy_intp dims_{name}[] = {{{dims}}};
static casadi_int *iw_{name} = NULL;
static casadi_real *w_{name} = NULL;
static casadi_real *stacked_{name} = NULL;  /* the CasADi result, copied out under the GIL */
static npy_intp dof_{name} = 0;
static Py_ssize_t arity_{name} = 0;

static int setup_{name}(void) {{
    if (w_{name} != NULL) return 0;  /* the library loaded again under another name */
    if ({ndim} != 3) {{
        PyErr_SetString(PyExc_RuntimeError, "derive extension: {name} is not (n, rows, columns)");
        return -1;
    }}
    if (allocate_work({name}_work, "{name}", &iw_{name}, &w_{name}) != 0) return -1;
    stacked_{name} = (casadi_real *)PyMem_Calloc(
        (size_t)(dims_{name}[0] * dims_{name}[1] * dims_{name}[2]), sizeof(casadi_real));
    if (stacked_{name} == NULL) {{ PyErr_NoMemory(); return -1; }}
    dof_{name} = (npy_intp){name}_sparsity_in(0)[0];
    arity_{name} = (Py_ssize_t){name}_n_in();
    return 0;
}}

static PyObject *call_{name}(PyObject *self, PyObject *const *args, size_t nargsf,
                             PyObject *kwnames);
static PyMethodDef def_{name} = {{"{name}", (PyCFunction)(void (*)(void))call_{name},
                                  METH_FASTCALL | METH_KEYWORDS, NULL}};

static PyObject *call_{name}(PyObject *self, PyObject *const *args, size_t nargsf,
                             PyObject *kwnames) {{
    const npy_intp count = dims_{name}[0], *matrix = dims_{name} + 1;
    const size_t bytes = (size_t)(matrix[0] * matrix[1]) * sizeof(casadi_real);
    PyObject *out;
    const casadi_real *arg[64] = {{NULL}};
    casadi_real *res[64] = {{NULL}};
    if (!plain_call(args, nargsf, kwnames, arity_{name}, dof_{name}, arg, &out))
        return fall_back(self, args, nargsf, kwnames);
    if (out != NULL) {{
        if (!PyTuple_CheckExact(out) || PyTuple_GET_SIZE(out) != count)
            return fall_back(self, args, nargsf, kwnames);
        for (npy_intp k = 0; k < count; ++k)
            if (!plain_output(PyTuple_GET_ITEM(out, k), 2, matrix))
                return fall_back(self, args, nargsf, kwnames);
    }}
    PyObject *result;
    if (out != NULL) {{
        Py_INCREF(out);
        result = out;
    }} else {{
        result = PyTuple_New(count);
        if (result == NULL) return NULL;
        for (npy_intp k = 0; k < count; ++k) {{
            PyObject *array = PyArray_SimpleNew(2, (npy_intp *)matrix, NPY_DOUBLE);
            if (array == NULL) {{ Py_DECREF(result); return NULL; }}
            PyTuple_SET_ITEM(result, k, array);
        }}
    }}
    /* Into the stacked buffer first: an out array may overlap an input. */
    res[0] = stacked_{name};
    if ({name}(arg, res, iw_{name}, w_{name}, 0) != 0) {{
        Py_DECREF(result);
        PyErr_SetString(PyExc_RuntimeError, "derive extension: {name} failed");
        return NULL;
    }}
    for (npy_intp k = 0; k < count; ++k)
        memcpy(PyArray_DATA((PyArrayObject *)PyTuple_GET_ITEM(result, k)),
               (const char *)stacked_{name} + (size_t)k * bytes, bytes);
    return result;
}}
"""

_INVERSE_KINEMATICS = r"""
/* inverse_kinematics(pose[, free], out=None): pose a plain (4, 4) array, free a float. */
static npy_intp dims_{name}[2] = {{0, 0}};  /* (IK_SOLUTIONS, DOF), from the sparsity */
static casadi_int *iw_{name} = NULL;
static casadi_real *w_{name} = NULL;
static Py_ssize_t arity_{name} = 0;

static int setup_{name}(void) {{
    if (w_{name} != NULL) return 0;  /* the library loaded again under another name */
    if ({name}_n_in() < 1 || {name}_n_in() > 2) {{
        PyErr_SetString(PyExc_RuntimeError, "derive extension: {name} takes 1 or 2 inputs");
        return -1;
    }}
    if (allocate_work({name}_work, "{name}", &iw_{name}, &w_{name}) != 0) return -1;
    const casadi_int *sparsity = {name}_sparsity_out(0);  /* DOF x IK_SOLUTIONS, dense */
    dims_{name}[0] = (npy_intp)sparsity[1];
    dims_{name}[1] = (npy_intp)sparsity[0];
    arity_{name} = (Py_ssize_t){name}_n_in();
    return 0;
}}

static PyObject *call_{name}(PyObject *self, PyObject *const *args, size_t nargsf,
                             PyObject *kwnames);
static PyMethodDef def_{name} = {{"{name}", (PyCFunction)(void (*)(void))call_{name},
                                  METH_FASTCALL | METH_KEYWORDS, NULL}};

static PyObject *call_{name}(PyObject *self, PyObject *const *args, size_t nargsf,
                             PyObject *kwnames) {{
    Py_ssize_t nargs = PyVectorcall_NARGS(nargsf);
    PyObject *out = NULL;
    const casadi_real *arg[64] = {{NULL}};  /* this call's own: only the work is shared */
    casadi_real *res[64] = {{NULL}};
    casadi_real free_value = 0.0;
    if (nargs != arity_{name}) return fall_back(self, args, nargsf, kwnames);
    if (kwnames != NULL && PyTuple_GET_SIZE(kwnames) > 0) {{
        if (PyTuple_GET_SIZE(kwnames) != 1
            || PyUnicode_CompareWithASCIIString(PyTuple_GET_ITEM(kwnames, 0), "out") != 0)
            return fall_back(self, args, nargsf, kwnames);
        out = args[nargs];
        if (out == Py_None) out = NULL;
    }}
    PyObject *pose = args[0];
    if (!PyArray_CheckExact(pose)) return fall_back(self, args, nargsf, kwnames);
    PyArrayObject *array = (PyArrayObject *)pose;
    if (PyArray_TYPE(array) != NPY_DOUBLE || !PyArray_ISNOTSWAPPED(array)
        || PyArray_NDIM(array) != 2 || PyArray_DIM(array, 0) != 4 || PyArray_DIM(array, 1) != 4
        || !PyArray_ISCARRAY_RO(array)) return fall_back(self, args, nargsf, kwnames);
    arg[0] = (const casadi_real *)PyArray_DATA(array);
    if (nargs == 2) {{
        if (!PyFloat_CheckExact(args[1])) return fall_back(self, args, nargsf, kwnames);
        free_value = PyFloat_AS_DOUBLE(args[1]);
        arg[1] = &free_value;
    }}
    PyObject *result;
    if (out != NULL) {{
        if (!plain_output(out, 2, dims_{name}) || overlaps(pose, out))
            return fall_back(self, args, nargsf, kwnames);
        Py_INCREF(out);
        result = out;
    }} else {{
        result = PyArray_SimpleNew(2, dims_{name}, NPY_DOUBLE);
        if (result == NULL) return NULL;
    }}
    res[0] = (casadi_real *)PyArray_DATA((PyArrayObject *)result);
    if ({name}(arg, res, iw_{name}, w_{name}, 0) != 0) {{
        Py_DECREF(result);
        PyErr_SetString(PyExc_RuntimeError, "derive extension: {name} failed");
        return NULL;
    }}
    return result;
}}
"""

_MODULE = r"""
static PyMethodDef *routine_definitions[] = {{{table}}};

/* _bind(index, fallback): routine ``index``'s C function with ``fallback`` as its self. */
static PyObject *bind(PyObject *module, PyObject *args) {{
    Py_ssize_t index;
    PyObject *fallback;
    if (!PyArg_ParseTuple(args, "nO", &index, &fallback)) return NULL;
    if (index < 0 || index >= {count} || !PyCallable_Check(fallback)) {{
        PyErr_SetString(PyExc_ValueError, "expected a routine index below {count} and a callable");
        return NULL;
    }}
    return PyCFunction_NewEx(routine_definitions[index], fallback, module);
}}

static PyMethodDef methods[] = {{
    {{"_bind", (PyCFunction)bind, METH_VARARGS, NULL}},
    {{NULL, NULL, 0, NULL}}
}};

static struct PyModuleDef definition = {{
    PyModuleDef_HEAD_INIT, "{module}", "derive: compiled single calls", -1, methods
}};

PyMODINIT_FUNC PyInit_{module}(void) {{
    import_array();
{setup}
    return PyModule_Create(&definition);
}}
"""
