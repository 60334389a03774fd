"""MuJoCo's ``mj_step``, callable from compiled code.

:func:`step` advances a model's data ``n`` physics steps through the C function the
Python bindings call, given the addresses of the ``mjModel`` and ``mjData`` they wrap
(``MjModel._address``, ``MjData._address``). Compiled by numba it is a direct call of
``mj_step`` in ``libmujoco`` (loaded into the process by the bindings); under
``NUMBA_DISABLE_JIT=1`` the same function calls it through ctypes. Either way the
physics is the bindings' own, bit for bit, so a kernel that steps MuJoCo itself never
returns to Python between steps.
"""

from __future__ import annotations

import ctypes

import llvmlite.binding as llvm
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

from twr.core.jit import ENGINE, njit
from twr.model.timers import mujoco_library_path

_LIBRARY = mujoco_library_path()

if ENGINE == "jit":
    # The symbol mj_step resolves in compiled code once the library is in the process's
    # symbol table; cached machine code refers to it by name, not by address.
    llvm.load_library_permanently(_LIBRARY)

    @intrinsic
    def _mj_step(typingctx, model_address, data_address):
        """Calls ``mj_step(model, data)`` with the two addresses (ints)."""
        signature = types.void(types.intp, types.intp)

        def codegen(context, builder, sig, args):
            pointer = ir.IntType(8).as_pointer()
            function = cgutils.get_or_insert_function(
                builder.module, ir.FunctionType(ir.VoidType(), [pointer, pointer]), "mj_step"
            )
            builder.call(
                function, [builder.inttoptr(args[0], pointer), builder.inttoptr(args[1], pointer)]
            )
            return context.get_dummy_value()

        return signature, codegen

else:
    _c_step = ctypes.CDLL(_LIBRARY).mj_step
    _c_step.argtypes = (ctypes.c_void_p, ctypes.c_void_p)
    _c_step.restype = None

    def _mj_step(model_address: int, data_address: int) -> None:
        _c_step(model_address, data_address)


@njit
def step(model_address: int, data_address: int, n: int) -> None:
    """Advances the data at ``data_address`` ``n`` physics steps of the model at
    ``model_address``, as ``mujoco.mj_step(model, data, n)`` does."""
    for _ in range(n):
        _mj_step(model_address, data_address)
