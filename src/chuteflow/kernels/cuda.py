"""The CUDA step (numba-cuda): ``run.backend = "cuda"``.

The rules are not written here: every kernel calls the per-cell functions of
:mod:`chuteflow.kernels.physics` (``_cell``, ``_land``, ``_inlet_column``, ``_held_column``),
which numba-cuda compiles as device functions from the same Python source the CPU compiles.
This module is only the GPU's schedule of them. One synchronous step is three launches:

1. *inlet* (one thread per column, only for an inflow top edge): the ghost row emits from the
   heights at the start of the step into the deposit array ``D``, or (``inflow_rule = held``)
   resets row 0 before the cells read it;
2. *cells* (one thread per cell): the full rule of the cell reads the heights ``Z`` of the start
   of the step and the cell's own velocity memory; what it emits is taken off ``D[cell]`` and
   added to ``D[landing cell]``, both with an integer atomic add;
3. *apply* (one thread per cell): ``Z += D``, ``D = 0``.

Integer addition is associative, so the heights do not depend on the order in which threads
add: the result is the CPU's bit for bit. Floating-point contraction (``a * b + c`` fused into
one rounding) would change bits, so every kernel is compiled with NVVM's ``-fma=0``
(:func:`_no_fma`). ``rules.update = sequential`` (each cell reads what the cells before it
left) is serial by definition: one GPU thread runs the CPU's scan loop
(:func:`chuteflow.kernels.compiled._run_sequential`) unchanged, bit-identical and slow.

The state lives on the device while :func:`hold` is open (``Model`` opens it around the steps
of one ``step`` call); the host arrays are written back when it closes, the counters after
every call. Outside ``hold``, :func:`advance` uploads, steps and downloads on its own.

Under ``NUMBA_ENABLE_CUDASIM=1`` numba-cuda runs the kernels as Python threads on the CPU (the
tests): the per-cell functions then run as their CPU-compiled selves, and :func:`_np` hands
them the simulated device arrays as NumPy arrays.
"""

from __future__ import annotations

import contextlib
import functools
import inspect
import weakref

import numpy as np
from numba import cuda, types
from numba.cuda.core import config as _cuda_config

from chuteflow.boundaries import INFLOW_DEPTH, INFLOW_GRADIENT, INFLOW_HEIGHT
from chuteflow.kernels.compiled import _run_sequential
from chuteflow.kernels.params import I_BOTTOM, I_INFLOW_HELD, I_INFLOW_Q, I_LEFT, I_RIGHT, I_SEQUENTIAL, I_TOP
from chuteflow.kernels.physics import _cell, _held_column, _inlet_column, _land

#: whether numba-cuda is its CPU simulator (NUMBA_ENABLE_CUDASIM=1)
SIMULATOR = bool(_cuda_config.ENABLE_CUDASIM)

#: threads per block (the simulator runs one Python thread per GPU thread: fewer there)
TPB = 32 if SIMULATOR else 256

_ACC_INFLOW, _ACC_OUT, _ACC_PEAK = 0, 1, 2

if SIMULATOR:
    def _np(a):
        """A simulated device array as the NumPy array it wraps (the CPU-compiled physics takes those)."""
        item = getattr(a, "_item", a)
        return getattr(item, "_ary", item)
else:
    @cuda.jit(device=True, inline="always")
    def _np(a):
        return a


@cuda.jit
def _k_inlet(Z, B, solid, vin, fp, ip, D, acc):
    """One thread per column: the inlet ghost row (or the held row 0) of one step."""
    i = cuda.grid(1)
    Zn, Bn, Sn, Vn, Fn, In = _np(Z), _np(B), _np(solid), _np(vin), _np(fp), _np(ip)
    nx = Zn.shape[1]
    if i >= nx:
        return
    if In[I_INFLOW_HELD] != 0:
        cuda.atomic.add(acc, _ACC_INFLOW, _held_column(Zn, Bn, Sn, i, In[I_INFLOW_Q]))
        return
    a, t = _inlet_column(Zn, Bn, Sn, Vn, Fn, In, i)
    if a != 0:
        cuda.atomic.add(acc, _ACC_INFLOW, a)
        if t >= 0:
            cuda.atomic.add(D, t, a)
        else:
            cuda.atomic.add(acc, _ACC_OUT, a)


@cuda.jit
def _k_cells(Z, B, solid, vx, vy, step, fp, ip, D, acc, want, dq, dkx, dky):
    """One thread per cell: the full rule (:func:`~chuteflow.kernels.physics._cell`), its
    emission scattered into ``D`` with integer atomics."""
    c = cuda.grid(1)
    Zn, Bn, Sn, In = _np(Z), _np(B), _np(solid), _np(ip)
    ny, nx = Zn.shape
    if c >= ny * nx:
        return
    j = c // nx
    i = c - j * nx
    a, kx, ky = _cell(j, i, Zn, Bn, Sn, _np(vx), _np(vy), step, _np(fp), In)
    if want:
        dq[j, i] = a
        dkx[j, i] = kx
        dky[j, i] = ky
    if a > 0:
        cuda.atomic.add(D, c, -a)
        t = _land(j, i, ky, kx, Sn, ny, nx, In[I_LEFT], In[I_RIGHT], In[I_TOP], In[I_BOTTOM], In, step)
        if t < 0:
            cuda.atomic.add(acc, _ACC_OUT, a)
        else:
            cuda.atomic.add(D, t, a)


@cuda.jit
def _k_apply(Z, D):
    """One thread per cell: the step's deposits added to the heights, the deposit array cleared."""
    c = cuda.grid(1)
    ny, nx = Z.shape
    if c < ny * nx:
        j = c // nx
        Z[j, c - j * nx] += D[c]
        D[c] = 0


@cuda.jit
def _k_sequential(Z, B, solid, vx, vy, vin, step0, nsteps, fp, ip, qin, tin, want, dq, dkx, dky, acc):
    """``rules.update = sequential`` on one thread: the CPU's scan loop itself."""
    if cuda.grid(1) == 0:
        inflow, out = _run_sequential(_np(Z), _np(B), _np(solid), _np(vx), _np(vy), _np(vin), step0, nsteps,
                                      _np(fp), _np(ip), _np(qin), _np(tin), want, _np(dq), _np(dkx), _np(dky))
        acc[_ACC_INFLOW] += inflow
        acc[_ACC_OUT] += out


@cuda.jit
def _k_peak(Z, acc):
    """The largest |height| into ``acc[_ACC_PEAK]`` (a grid-stride loop, one atomic per thread)."""
    ny, nx = Z.shape
    m = 0
    for c in range(cuda.grid(1), ny * nx, cuda.gridsize(1)):
        j = c // nx
        z = Z[j, c - j * nx]
        z = -z if z < 0 else z
        m = z if z > m else m
    cuda.atomic.max(acc, _ACC_PEAK, m)


def _compile_options() -> dict:
    """``fma=False`` where numba-cuda's ``cuda.jit`` takes it (a pending upstream option)."""
    from numba.cuda import dispatcher

    return {"fma": False} if "fma" in inspect.signature(dispatcher._Kernel.__init__).parameters else {}


@contextlib.contextmanager
def _no_fma():
    """While open, NVVM compiles with ``-fma=0``: no multiply-add contraction, so each product
    and sum is rounded on its own, as on the CPU. numba-cuda 0.30 has no option for it (its
    ``cuda.jit`` hard-codes the NVVM options), so the module function that hands the options
    to NVVM is wrapped for the duration of our compiles only."""
    from numba.cuda.cudadrv import nvvm

    orig = nvvm.compile_ir
    nvvm.compile_ir = functools.partial(_compile_ir_no_fma, orig)
    try:
        yield
    finally:
        nvvm.compile_ir = orig


def _compile_ir_no_fma(orig, llvmir, **options):
    options["fma"] = False
    return orig(llvmir, **options)


_I64, _F64, _B1 = types.int64, types.float64, types.boolean
_A2I, _A2F, _A2B = _I64[:, ::1], _F64[:, ::1], _B1[:, ::1]
_A1I, _A1F = _I64[::1], _F64[::1]
#: the one signature each kernel is compiled for (a launch with other types is refused, so
#: nothing is ever compiled outside :func:`_no_fma`)
_SIGNATURES = {
    "inlet": (_k_inlet, (_A2I, _A2I, _A2B, _A1F, _A1F, _A1I, _A1I, _A1I)),
    "cells": (_k_cells, (_A2I, _A2I, _A2B, _A2F, _A2F, _I64, _A1F, _A1I, _A1I, _A1I, _B1, _A2I, _A2I, _A2I)),
    "apply": (_k_apply, (_A2I, _A1I)),
    "sequential": (_k_sequential, (_A2I, _A2I, _A2B, _A2F, _A2F, _A1F, _I64, _I64, _A1F, _A1I, _A1I, _A1I, _B1,
                                   _A2I, _A2I, _A2I, _A1I)),
    "peak": (_k_peak, (_A2I, _A1I)),
}
_ready: dict = {}


def kernel(name: str):
    """The compiled kernel ``name`` of :data:`_SIGNATURES` (compiled on first use, without FMA)."""
    if name not in _ready:
        k, sig = _SIGNATURES[name]
        if not SIMULATOR:
            with _no_fma():
                k.compile(sig)
            k.disable_compile()
        _ready[name] = k
    return _ready[name]


def ptx(name: str) -> str:
    """The PTX of kernel ``name`` (for the GPU check: it must hold no ``fma``)."""
    k = kernel(name)
    return "\n".join(k.inspect_asm().values()) if hasattr(k, "inspect_asm") else ""


def _blocks(n: int) -> int:
    return max(1, (n + TPB - 1) // TPB)


class _Device:
    """The device copy of one State: its arrays, the deposit array and the counters."""

    def __init__(self, state):
        ny, nx = state.height.shape
        s = state
        self.Z, self.B, self.solid = cuda.to_device(s.height), cuda.to_device(s.base), cuda.to_device(s.solid)
        self.vx, self.vy, self.vin = cuda.to_device(s.vx), cuda.to_device(s.vy), cuda.to_device(s.inflow_memory)
        self.D = cuda.to_device(np.zeros(ny * nx, dtype=np.int64))
        self.acc = cuda.to_device(np.zeros(4, dtype=np.int64))
        self.qin = cuda.to_device(np.zeros(nx, dtype=np.int64))
        self.tin = cuda.to_device(np.full(nx, -1, dtype=np.int64))
        self.none = cuda.to_device(np.zeros((1, 1), dtype=np.int64))  # diagnostics not wanted
        self.diag = None
        self.params = None

    def set_params(self, fp, ip):
        key = (fp.tobytes(), ip.tobytes())
        if self.params is None or self.params[0] != key:
            self.params = (key, cuda.to_device(fp), cuda.to_device(ip))
        return self.params[1], self.params[2]

    def diag_arrays(self, shape):
        if self.diag is None:
            self.diag = tuple(cuda.to_device(np.zeros(shape, dtype=np.int64)) for _ in range(3))
        return self.diag

    def download(self, state):
        self.Z.copy_to_host(state.height)
        self.vx.copy_to_host(state.vx)
        self.vy.copy_to_host(state.vy)
        self.vin.copy_to_host(state.inflow_memory)


#: the States now held on the device (by id; the weak reference drops a collected one)
_held: dict[int, tuple[weakref.ref, _Device]] = {}


def _device_of(state):
    entry = _held.get(id(state))
    if entry is not None and entry[0]() is state:
        return entry[1]
    return None


@contextlib.contextmanager
def hold(state):
    """Keep ``state`` on the device while open: :func:`advance` and :func:`peak` then work on
    the device copy; the arrays come back to ``state`` (in place) when it closes."""
    if _device_of(state) is not None:  # nested: the outer one owns it
        yield
        return
    dev = _Device(state)
    _held[id(state)] = (weakref.ref(state), dev)
    try:
        yield
    finally:
        del _held[id(state)]
        dev.download(state)


def peak(state) -> int:
    """The largest |height| of ``state`` (on the device while it is held)."""
    dev = _device_of(state)
    if dev is None:
        h = state.height
        return max(abs(int(h.max())), abs(int(h.min())))
    dev.acc[_ACC_PEAK:_ACC_PEAK + 1].copy_to_device(np.zeros(1, dtype=np.int64))
    kernel("peak")[_blocks(min(state.height.size, 1 << 20)), TPB](dev.Z, dev.acc)
    return int(dev.acc[_ACC_PEAK:_ACC_PEAK + 1].copy_to_host()[0])


def advance(state, nsteps, params, *, run=None, diagnostics=None) -> None:
    """The backend's step (:mod:`chuteflow.kernels.backends`): ``nsteps`` steps of ``state``
    in place, on the device."""
    if nsteps <= 0:
        return
    dev = _device_of(state)
    if dev is None:
        with hold(state):
            advance(state, nsteps, params, run=run, diagnostics=diagnostics)
        return
    fp, ip = params.packed()
    dfp, dip = dev.set_params(fp, ip)
    ny, nx = state.height.shape
    want = diagnostics is not None
    dq, dkx, dky = dev.diag_arrays((ny, nx)) if want else (dev.none, dev.none, dev.none)
    dev.acc.copy_to_device(np.zeros(4, dtype=np.int64))
    step0 = int(state.step)
    if ip[I_SEQUENTIAL] != 0:
        kernel("sequential")[1, 1](dev.Z, dev.B, dev.solid, dev.vx, dev.vy, dev.vin, step0, int(nsteps), dfp, dip,
                                   dev.qin, dev.tin, want, dq, dkx, dky, dev.acc)
    else:
        inlet = ip[I_TOP] in (INFLOW_GRADIENT, INFLOW_DEPTH, INFLOW_HEIGHT)
        k_inlet, k_cells, k_apply = kernel("inlet"), kernel("cells"), kernel("apply")
        cells, cols = _blocks(ny * nx), _blocks(nx)
        for s in range(nsteps):
            last = want and s == nsteps - 1
            if inlet:
                k_inlet[cols, TPB](dev.Z, dev.B, dev.solid, dev.vin, dfp, dip, dev.D, dev.acc)
            k_cells[cells, TPB](dev.Z, dev.B, dev.solid, dev.vx, dev.vy, step0 + s, dfp, dip, dev.D, dev.acc, last,
                                dq if last else dev.none, dkx if last else dev.none, dky if last else dev.none)
            k_apply[cells, TPB](dev.Z, dev.D)
    acc = dev.acc.copy_to_host()
    state.inflow += int(acc[_ACC_INFLOW])
    state.outflow += int(acc[_ACC_OUT])
    state.step += nsteps
    if want:
        diagnostics.update(moved=dq.copy_to_host(), hop_x=dkx.copy_to_host(), hop_y=dky.copy_to_host())


def unavailable() -> str | None:
    """Why the CUDA backend cannot run here (one line), or None when it can."""
    if SIMULATOR:
        return None
    try:
        if cuda.is_available():
            return None
    except Exception as exc:  # noqa: BLE001 - a broken driver install: say what it said
        return f"run.backend = 'cuda' needs a working NVIDIA GPU: numba-cuda says {str(exc).splitlines()[0]}"
    return ("run.backend = 'cuda' needs an NVIDIA GPU and its driver: none was found (numba-cuda's "
            "cuda.is_available() is False); set NUMBA_ENABLE_CUDASIM=1 to run it on the CPU simulator (very slow)")
