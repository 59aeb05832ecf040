"""DAQP's C entry point, for compiled callers: ``daqp_quadprog`` without the Python wrapper.

``daqp.solve`` spends most of its time on a 2-variable QP in its Python layer
(argument parsing, output arrays, the info dict); the C solver itself takes a
couple of microseconds. The cascade's compiled kernels call ``daqp_quadprog``
directly through :func:`daqp_call` (compiled, numba): the function's address in the
``daqp`` extension module that is already loaded, and its argument structs laid out
as in DAQP's ``types.h`` and ``api.h``, written into a word array.

Struct layouts are an ABI, not an API, so the direct path is taken only when

* the installed DAQP is a version whose headers were read for these layouts
  (:data:`LAYOUT_VERSIONS`), on a little-endian 64-bit machine,
* the extension module exports ``daqp_quadprog`` and ``daqp_default_settings``,
* a self-test agrees with ``daqp.solve`` on a QP with bounds and rows, and
* ``HQP_DAQP_NATIVE`` is not set to ``0``.

Otherwise :func:`load` returns ``None`` and DAQP is called through ``daqp.solve``:
the same answers, slower.

Layouts, DAQP 0.11 (x86-64 / aarch64 C ABI, 8-byte words):

``DAQPProblem`` (10 words): ``n | m << 32``, ``ms``, ``H*``, ``f*``, ``A*``, ``bupper*``,
``blower*``, ``sense*``, ``break_points*``, ``nh | problem_type << 32``.

``DAQPResult`` (8 words): ``x*``, ``lam*``, ``fval``, ``soft_slack``,
``exitflag | iter << 32``, ``nodes``, ``solve_time``, ``setup_time``.

``DAQPSettings``: :class:`DAQPSettings` below, filled by DAQP's own
``daqp_default_settings`` and then by the back-end's settings.
"""

from __future__ import annotations

import ctypes
import os
import sys
from dataclasses import dataclass
from functools import cache
from importlib import metadata
from typing import Any

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

#: DAQP versions (prefixes) whose C headers these layouts were written from
LAYOUT_VERSIONS = ("0.11.",)

# the word array a kernel gets (int64): three addresses, then the structs
W_SOLVE, W_SETTINGS, W_RETRY = 0, 1, 2  # daqp_quadprog, the settings, the retry settings
W_PROBLEM, W_RESULT = 3, 13  # DAQPProblem (10 words), DAQPResult (8 words)
W_SIZE = 21


class DAQPSettings(ctypes.Structure):
    """``DAQPSettings`` of DAQP 0.11's ``types.h``, field for field."""

    _fields_ = [
        ("primal_tol", ctypes.c_double),
        ("dual_tol", ctypes.c_double),
        ("zero_tol", ctypes.c_double),
        ("pivot_tol", ctypes.c_double),
        ("progress_tol", ctypes.c_double),
        ("cycle_tol", ctypes.c_int),
        ("iter_limit", ctypes.c_int),
        ("fval_bound", ctypes.c_double),
        ("eps_prox", ctypes.c_double),
        ("eta_prox", ctypes.c_double),
        ("rho_soft", ctypes.c_double),
        ("rel_subopt", ctypes.c_double),
        ("abs_subopt", ctypes.c_double),
        ("sing_tol", ctypes.c_double),
        ("refactor_tol", ctypes.c_double),
        ("time_limit", ctypes.c_double),
        ("w_soft", ctypes.c_double),
        ("eq_reduction", ctypes.c_int),
        ("presolve", ctypes.c_int),
    ]


@dataclass(frozen=True)
class NativeDaqp:
    """What a kernel needs to call DAQP: addresses, and the settings structs kept alive here.

    ``words()[0:3]`` hold the addresses of ``daqp_quadprog``, of the settings and of
    the retry settings (``eps_prox = 1e-8``, taken on a false infeasibility, as the
    Python path does); the kernels write the problem and result structs after them.
    """

    settings: DAQPSettings
    retry: DAQPSettings
    solve_address: int

    def words(self) -> np.ndarray:
        """A fresh word array for the kernels (one per workspace: the structs are written in it)."""
        words = np.zeros(W_SIZE, dtype=np.int64)
        words[0] = self.solve_address
        words[1] = ctypes.addressof(self.settings)
        words[2] = ctypes.addressof(self.retry)
        return words


@cache
def _library() -> tuple[int, Any, ctypes.CDLL] | None:
    """``(address of daqp_quadprog, daqp_default_settings, the library)``, or ``None`` where not usable.

    The library handle is kept with them: the address must stay valid for the process.
    """
    if os.environ.get("HQP_DAQP_NATIVE", "1") == "0":
        return None
    if sys.byteorder != "little" or ctypes.sizeof(ctypes.c_void_p) != 8:
        return None
    try:
        import daqp

        version = metadata.version("daqp")
        if not version.startswith(LAYOUT_VERSIONS):
            return None
        lib = ctypes.CDLL(daqp.__file__)
        solve, defaults = lib.daqp_quadprog, lib.daqp_default_settings
    except (ImportError, OSError, AttributeError, metadata.PackageNotFoundError):
        return None
    defaults.argtypes = [ctypes.POINTER(DAQPSettings)]
    defaults.restype = None
    return ctypes.cast(solve, ctypes.c_void_p).value, defaults, lib


def load(settings: dict[str, Any]) -> NativeDaqp | None:
    """The direct path with these DAQP settings, or ``None`` (see the module docstring)."""
    try:
        return _load(tuple(sorted(settings.items())))
    except TypeError:  # an unhashable setting value: daqp.solve will judge it
        return None


@cache
def _load(items: tuple[tuple[str, Any], ...]) -> NativeDaqp | None:
    settings = dict(items)
    lib = _library()
    if lib is None:
        return None
    address, defaults, _ = lib
    structs = []
    for extra in ({}, {"eps_prox": 1e-8}):
        s = DAQPSettings()
        defaults(ctypes.byref(s))
        for name, value in {**settings, **extra}.items():
            if name not in dict(DAQPSettings._fields_):
                return None  # a setting the struct has no field for: let daqp.solve judge it
            try:
                setattr(s, name, value)
            except TypeError:
                return None
        structs.append(s)
    if "eps_prox" in settings:
        structs[1] = structs[0]  # the caller chose eps_prox: no retry with another one
    native = NativeDaqp(structs[0], structs[1], address)
    return native if _agrees_with_daqp_solve(native) else None


def _agrees_with_daqp_solve(native: NativeDaqp) -> bool:
    """Whether both ways give the same x and flag on a QP with bounds, rows and infinite bounds."""
    import daqp

    H = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, 0.1], [0.0, 0.1, 1.5]])
    f = np.array([-1.0, 2.0, -0.5])
    A = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, 0.0]])
    upper = np.array([0.2, np.inf, 0.3, 0.1, 0.5])
    lower = np.array([-0.2, -1.0, -np.inf, -np.inf, -0.5])
    x_ref, _, flag_ref, _ = daqp.solve(H, f, A, upper, lower, np.zeros(5, dtype=np.intc), **_as_kwargs(native))
    qbuf = np.concatenate((H.ravel(), f, A.ravel(), upper, lower, np.zeros(3 + 3)))  # then x, sense
    flag, _ = daqp_call(qbuf, 3, 2, 3, native.words())
    x = qbuf[-6:-3]
    return flag == flag_ref == 1 and bool(np.allclose(x, x_ref, rtol=0.0, atol=1e-12))


def _as_kwargs(native: NativeDaqp) -> dict[str, Any]:
    return {name: getattr(native.settings, name) for name, _ in DAQPSettings._fields_}


@intrinsic
def _call_void3(typingctx, fn, a, b, c):
    """Call the C function ``void fn(void*, void*, void*)`` at address ``fn`` (addresses as integers).

    The address is an argument, not a constant, so functions using this can be cached.
    """
    sig = types.void(types.intp, types.intp, types.intp, types.intp)

    def codegen(context, builder, signature, args):
        ptr = ir.IntType(8).as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [ptr, ptr, ptr])
        target = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(target, [builder.inttoptr(v, ptr) for v in args[1:]])
        return context.get_dummy_value()

    return sig, codegen


@njit(cache=True)
def daqp_call(qbuf, nx, rows, nbox, words):
    """Solve the QP laid out in ``qbuf`` with ``daqp_quadprog``; ``x`` lands after it in ``qbuf``.

    ``qbuf`` holds, one after the other, ``H`` (nx x nx, row-major), ``f`` (nx), ``A``
    (rows x nx), ``upper`` and ``lower`` (nbox + rows each: the box of the first
    ``nbox`` variables, then the rows), then room for ``x`` (nx) and DAQP's ``sense``
    flags (int32, zeroed here: every constraint an inactive inequality). Returns
    DAQP's exit flag and iterations. A false infeasibility or cycling (flags
    -1, -2) is solved again with the retry settings, as the Python path does.
    """
    m = nbox + rows
    o_f = nx * nx
    o_a = o_f + nx
    o_up = o_a + rows * nx
    o_lo = o_up + m
    o_x = o_lo + m
    o_sense = o_x + nx
    for i in range((m + 1) // 2):
        qbuf[o_sense + i] = 0.0  # the bits of two int32 zeros: every row an inequality, inactive
    base = qbuf.ctypes.data
    problem = words[W_PROBLEM : W_PROBLEM + 10]
    problem[0] = nx | (m << 32)
    problem[1] = nbox
    problem[2] = base + 8 * 0
    problem[3] = base + 8 * o_f
    problem[4] = base + 8 * o_a if rows else 0
    problem[5] = base + 8 * o_up if m else 0
    problem[6] = base + 8 * o_lo if m else 0
    problem[7] = base + 8 * o_sense if m else 0
    problem[8] = 0  # no break points
    problem[9] = 0  # nh = 0, a QP
    result = words[W_RESULT : W_RESULT + 8]
    result[:] = 0
    result[0] = base + 8 * o_x
    addr = words.ctypes.data
    _call_void3(words[W_SOLVE], addr + 8 * W_RESULT, addr + 8 * W_PROBLEM, words[W_SETTINGS])
    flag = np.int32(result[4] & 0xFFFFFFFF)
    if (flag == -1 or flag == -2) and words[W_RETRY] != words[W_SETTINGS]:
        for i in range((m + 1) // 2):
            qbuf[o_sense + i] = 0.0
        result[:] = 0
        result[0] = base + 8 * o_x
        _call_void3(words[W_SOLVE], addr + 8 * W_RESULT, addr + 8 * W_PROBLEM, words[W_RETRY])
        flag = np.int32(result[4] & 0xFFFFFFFF)
    iterations = result[4] >> 32
    return flag, iterations
