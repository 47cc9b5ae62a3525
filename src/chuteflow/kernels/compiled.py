"""The compiled step (Numba): the hot loop of chuteflow.

Numba is used because it compiles plain array code to vectorised machine code with threads
(``prange``) from inside the Python package, with an on-disk cache, no C toolchain at install
time, and wheels on every platform the field uses. The maths of the step is stated in
``docs/model.md``; :mod:`chuteflow.kernels.reference` is a plain, independent statement of the
same rule used as the oracle in the tests. Both must agree bit for bit.

Structure of one step (synchronous update):

1. *emit* (parallel over rows): every cell reads its four neighbours in the state at the start
   of the step, computes its signed gradient vector, updates its velocity memory in place (it
   reads only its own previous value), and records the integer amount ``q`` it emits and the
   flat index of the cell it lands on (``-1``: it left through an outlet).
2. *deposit*: integer adds. Integer addition is associative, so the result is the same for any
   order of deposits and any number of threads.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from chuteflow.boundaries import (
    FREE_OUTFLOW, INFLOW_DEPTH, INFLOW_GRADIENT, INFLOW_HEIGHT, OUTFLOW_GRADIENT, PERIODIC,
    STRESS_FREE, NO_SLIP, WALL_FRICTION,
)
from chuteflow.kernels.fixedpoint import INV_SCALE, SCALE
from chuteflow.kernels.params import (
    F_ALPHA, F_BETA, F_BODY, F_DELTA, F_KEEP, F_WALLF, I_BOTTOM, I_INFLOW_Q, I_LEFT,
    I_OUTFLOW_Q, I_RIGHT, I_ROUGH, I_ROUGH_RULE, I_ROUNDING, I_SEED, I_STALL_RESET, I_TOP,
)

_OPTS = dict(cache=True, nogil=True, error_model="numpy")

_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_K0 = np.uint64(0x9E3779B97F4A7C15)
_S30 = np.uint64(30)
_S27 = np.uint64(27)
_S31 = np.uint64(31)
_S11 = np.uint64(11)
_EIGHT = np.uint64(8)
_ONE = np.uint64(1)
TWO_M53 = 2.0 ** -53
HOP_CAP = 1.0e12

STREAM_TIE_X, STREAM_TIE_Y, STREAM_NOISE_X, STREAM_NOISE_Y = 0, 1, 2, 3


@njit(**_OPTS)
def _mix(z):
    z = (z ^ (z >> _S30)) * _M1
    z = (z ^ (z >> _S27)) * _M2
    return z ^ (z >> _S31)


@njit(**_OPTS)
def rand_u64(seed, step, idx, stream):
    """Counter-based random word keyed on (seed, step, cell, stream)."""
    h = _mix(np.uint64(seed) ^ _K0)
    h = _mix(h ^ np.uint64(step))
    return _mix(h ^ (np.uint64(idx) * _EIGHT + np.uint64(stream)))


@njit(**_OPTS)
def _uniform(seed, step, idx, stream):
    return float(rand_u64(seed, step, idx, stream) >> _S11) * TWO_M53


@njit(**_OPTS)
def _choose(dm, dp, seed, step, idx, stream):
    """Signed drop of Eq. (1): dm/dp are the drops toward -1/+1 (integers)."""
    if dm <= 0 and dp <= 0:
        return 0
    if dp > dm:
        return dp
    if dm > dp:
        return -dm
    if rand_u64(seed, step, idx, stream) & _ONE:
        return dp
    return -dm


@njit(**_OPTS)
def _hop(x, rounding):
    if x > HOP_CAP:
        x = HOP_CAP
    elif x < -HOP_CAP:
        x = -HOP_CAP
    if rounding == 0:
        return int(x)
    a = int(math.floor(abs(x) + 0.5))
    return a if x >= 0.0 else -a


@njit(**_OPTS)
def _map(t, n, lo, hi):
    """Index ``t`` mapped into [0, n) by the edge rules; -1 when it leaves through an outlet."""
    while True:
        if 0 <= t < n:
            return t
        if t < 0:
            if lo == PERIODIC:
                return t % n
            if lo == STRESS_FREE and n > 1:
                if hi == STRESS_FREE:
                    p = 2 * (n - 1)
                    t = t % p
                    return t if t < n else p - t
                t = -t
                continue
            return 0
        if hi == PERIODIC:
            return t % n
        if hi == OUTFLOW_GRADIENT or hi == FREE_OUTFLOW:
            return -1
        if hi == STRESS_FREE and n > 1:
            if lo == STRESS_FREE:
                p = 2 * (n - 1)
                t = t % p
                return t if t < n else p - t
            t = 2 * (n - 1) - t
            continue
        return n - 1


@njit(**_OPTS)
def _land(j, i, ky, kx, solid, ny, nx, left, right, top, bottom):
    """Flat index where a hop (ky, kx) from (j, i) lands; -1 if it leaves the domain.

    A hop whose landing cell is solid is walked back along its straight line, one cell of its
    longer component at a time, to the first open cell (at worst its source).
    """
    ty = _map(j + ky, ny, top, bottom)
    tx = _map(i + kx, nx, left, right)
    if ty < 0 or tx < 0:
        return -1
    if not solid[ty, tx]:
        return ty * nx + tx
    ak, aky = abs(kx), abs(ky)
    kk = ak if ak > aky else aky
    for m in range(kk - 1, 0, -1):
        sx = (ak * m) // kk
        sy = (aky * m) // kk
        if kx < 0:
            sx = -sx
        if ky < 0:
            sy = -sy
        ty = _map(j + sy, ny, top, bottom)
        tx = _map(i + sx, nx, left, right)
        if ty >= 0 and tx >= 0 and not solid[ty, tx]:
            return ty * nx + tx
    return j * nx + i


@njit(**_OPTS)
def _inflow_ghost(Z, B, i, ny, top, inflow_q):
    if top == INFLOW_GRADIENT:
        return Z[0, i] + inflow_q
    if top == INFLOW_DEPTH:
        bg = 2 * B[0, i] - B[1, i] if ny > 1 else B[0, i]
        return bg + inflow_q
    return B[0, i] + inflow_q  # INFLOW_HEIGHT


@njit(**_OPTS)
def _emit_row(j, Z, B, solid, vx, vy, q, tgt, kxs, kys, step, fp, ip, diag):
    ny, nx = Z.shape
    alpha, beta, keep, delta = fp[F_ALPHA], fp[F_BETA], fp[F_KEEP], fp[F_DELTA]
    body, wallf = fp[F_BODY], fp[F_WALLF]
    rough, rough_rule, rounding, stall_reset = ip[I_ROUGH], ip[I_ROUGH_RULE], ip[I_ROUNDING], ip[I_STALL_RESET]
    left, right, top, bottom = ip[I_LEFT], ip[I_RIGHT], ip[I_TOP], ip[I_BOTTOM]
    inflow_q, outflow_q, seed = ip[I_INFLOW_Q], ip[I_OUTFLOW_Q], ip[I_SEED]
    for i in range(nx):
        idx = j * nx + i
        if solid[j, i]:
            q[j, i] = 0
            tgt[j, i] = idx
            vx[j, i] = 0.0
            vy[j, i] = 0.0
            if diag:
                kxs[j, i] = 0
                kys[j, i] = 0
            continue
        zc = Z[j, i]
        # --- neighbours (ghost values at edges, the cell's own height for solid neighbours)
        if i > 0:
            zl = zc if solid[j, i - 1] else Z[j, i - 1]
        elif left == PERIODIC:
            zl = zc if solid[j, nx - 1] else Z[j, nx - 1]
        elif left == STRESS_FREE and nx > 1:
            zl = zc if solid[j, 1] else Z[j, 1]
        else:
            zl = zc
        if i < nx - 1:
            zr = zc if solid[j, i + 1] else Z[j, i + 1]
        elif right == PERIODIC:
            zr = zc if solid[j, 0] else Z[j, 0]
        elif right == STRESS_FREE and nx > 1:
            zr = zc if solid[j, nx - 2] else Z[j, nx - 2]
        else:
            zr = zc
        if j > 0:
            zu = zc if solid[j - 1, i] else Z[j - 1, i]
        elif top == PERIODIC:
            zu = zc if solid[ny - 1, i] else Z[ny - 1, i]
        elif top == STRESS_FREE and ny > 1:
            zu = zc if solid[1, i] else Z[1, i]
        elif top == INFLOW_GRADIENT or top == INFLOW_DEPTH or top == INFLOW_HEIGHT:
            zu = _inflow_ghost(Z, B, i, ny, top, inflow_q)
        else:
            zu = zc
        if j < ny - 1:
            zd = zc if solid[j + 1, i] else Z[j + 1, i]
        elif bottom == PERIODIC:
            zd = zc if solid[0, i] else Z[0, i]
        elif bottom == STRESS_FREE and ny > 1:
            zd = zc if solid[ny - 2, i] else Z[ny - 2, i]
        elif bottom == OUTFLOW_GRADIENT:
            zd = zc - outflow_q
        elif bottom == FREE_OUTFLOW:
            drop = 0
            if ny > 1 and not solid[ny - 2, i]:
                drop = Z[ny - 2, i] - zc
            if drop < 1:
                drop = 1
            zd = zc - drop
        else:
            zd = zc
        # --- Eq. (1a), with the rough-bottom rule of section 2.4
        if rough != 0 and rough_rule == 0:
            sx = _choose(zl - zc, zr - zc, seed, step, idx, STREAM_TIE_X)
        else:
            sx = _choose(zc - zl, zc - zr, seed, step, idx, STREAM_TIE_X)
            if rough != 0:
                sx = -sx
        # --- Eq. (1b) plus the body force of section 2.5
        sy = _choose(zc - zu, zc - zd, seed, step, idx, STREAM_TIE_Y)
        gx = sx * INV_SCALE
        gy = sy * INV_SCALE + body
        # --- diffusion (2.1)
        if delta > 0.0:
            gx = gx + delta * (2.0 * _uniform(seed, step, idx, STREAM_NOISE_X) - 1.0)
            gy = gy + delta * (2.0 * _uniform(seed, step, idx, STREAM_NOISE_Y) - 1.0)
        wall = (i == 0 and (left == WALL_FRICTION or left == NO_SLIP)) or (
            i == nx - 1 and (right == WALL_FRICTION or right == NO_SLIP))
        if wall and wallf > 0.0 and ((i == 0 and left == WALL_FRICTION) or (i == nx - 1 and right == WALL_FRICTION)):
            a = abs(gy) - wallf
            if a < 0.0:
                a = 0.0
            gy = a if gy >= 0.0 else -a
        # --- viscosity (Eq. 4)
        wx = gx + keep * vx[j, i]
        wy = gy + keep * vy[j, i]
        if wall and ((i == 0 and left == NO_SLIP) or (i == nx - 1 and right == NO_SLIP)):
            wy = 0.0
        # --- transfer (Eqs. 2-3)
        kx = _hop(beta * wx, rounding)
        ky = _hop(beta * wy, rounding)
        mat = zc - B[j, i]
        amount = 0
        if (kx != 0 or ky != 0) and mat > 0:
            a = alpha * (abs(wx) + abs(wy)) * SCALE
            if a >= mat:
                amount = mat
            else:
                amount = int(a)
        if amount == 0 and stall_reset != 0:
            wx = 0.0
            wy = 0.0
        vx[j, i] = wx
        vy[j, i] = wy
        q[j, i] = amount
        if amount > 0:
            tgt[j, i] = _land(j, i, ky, kx, solid, ny, nx, left, right, top, bottom)
        else:
            tgt[j, i] = idx
        if diag:
            kxs[j, i] = kx if amount > 0 else 0
            kys[j, i] = ky if amount > 0 else 0


@njit(**_OPTS)
def _emit_inflow(Z, B, solid, vin, qin, tin, fp, ip):
    ny, nx = Z.shape
    top = ip[I_TOP]
    if not (top == INFLOW_GRADIENT or top == INFLOW_DEPTH or top == INFLOW_HEIGHT):
        return
    alpha, beta, keep, body = fp[F_ALPHA], fp[F_BETA], fp[F_KEEP], fp[F_BODY]
    rounding = ip[I_ROUNDING]
    for i in range(nx):
        qin[i] = 0
        tin[i] = -1
        if solid[0, i]:
            vin[i] = 0.0
            continue
        d = _inflow_ghost(Z, B, i, ny, top, ip[I_INFLOW_Q]) - Z[0, i]
        g = d * INV_SCALE if d > 0 else 0.0
        w = g + body + keep * vin[i]
        vin[i] = w
        k = _hop(beta * w, rounding)
        if k < 1:
            continue
        qin[i] = int(alpha * abs(w) * SCALE)
        # the ghost sits at row -1: a hop of k lands on row k - 1
        t = _map(k - 1, ny, top, ip[I_BOTTOM])
        if t < 0:
            tin[i] = -1
            continue
        while t > 0 and solid[t, i]:
            t -= 1
        tin[i] = t * nx + i


@njit(parallel=True, **_OPTS)
def _emit(Z, B, solid, vx, vy, q, tgt, kxs, kys, step, fp, ip, diag):
    for j in prange(Z.shape[0]):
        _emit_row(j, Z, B, solid, vx, vy, q, tgt, kxs, kys, step, fp, ip, diag)


@njit(**_OPTS)
def _deposit(Z, q, tgt, qin, tin):
    ny, nx = Z.shape
    zf = Z.reshape(-1)
    qf = q.reshape(-1)
    tf = tgt.reshape(-1)
    out = 0
    inflow = 0
    for c in range(ny * nx):
        a = qf[c]
        if a == 0:
            continue
        zf[c] -= a
        t = tf[c]
        if t >= 0:
            zf[t] += a
        else:
            out += a
    for i in range(qin.shape[0]):
        a = qin[i]
        if a == 0:
            continue
        inflow += a
        t = tin[i]
        if t >= 0:
            zf[t] += a
        else:
            out += a
    return inflow, out


@njit(**_OPTS)
def _advance_serial(Z, B, solid, vx, vy, vin, q, tgt, kxs, kys, qin, tin, step0, nsteps, fp, ip, diag):
    inflow = 0
    out = 0
    for s in range(nsteps):
        _emit_inflow(Z, B, solid, vin, qin, tin, fp, ip)
        for j in range(Z.shape[0]):
            _emit_row(j, Z, B, solid, vx, vy, q, tgt, kxs, kys, step0 + s, fp, ip, diag and s == nsteps - 1)
        a, b = _deposit(Z, q, tgt, qin, tin)
        inflow += a
        out += b
    return inflow, out


def advance(Z, B, solid, vx, vy, vin, step0, nsteps, fp, ip, *, parallel=True, diag=None):
    """Advance the state arrays in place by ``nsteps`` steps; returns (inflow, outflow).

    ``diag`` may be a dict that receives ``moved``, ``hop_x`` and ``hop_y`` of the last step.
    """
    ny, nx = Z.shape
    q = np.empty((ny, nx), dtype=np.int64)
    tgt = np.empty((ny, nx), dtype=np.int64)
    want = diag is not None
    kxs = np.zeros((ny, nx) if want else (1, 1), dtype=np.int32)
    kys = np.zeros((ny, nx) if want else (1, 1), dtype=np.int32)
    qin = np.zeros(nx, dtype=np.int64)
    tin = np.full(nx, -1, dtype=np.int64)
    if nsteps <= 0:
        return 0, 0
    if not parallel:
        inflow, out = _advance_serial(Z, B, solid, vx, vy, vin, q, tgt, kxs, kys, qin, tin,
                                      step0, nsteps, fp, ip, want)
    else:
        inflow = out = 0
        for s in range(nsteps):
            _emit_inflow(Z, B, solid, vin, qin, tin, fp, ip)
            _emit(Z, B, solid, vx, vy, q, tgt, kxs, kys, step0 + s, fp, ip, want and s == nsteps - 1)
            a, b = _deposit(Z, q, tgt, qin, tin)
            inflow += int(a)
            out += int(b)
    if want:
        diag["moved"] = q.copy()
        diag["hop_x"] = kxs
        diag["hop_y"] = kys
    return int(inflow), int(out)
