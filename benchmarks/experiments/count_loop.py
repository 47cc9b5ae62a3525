"""Instructions per iteration of the vector loops in assembly text (stdin), or, with ``--numba``,
in the compiled kernel's ``_move``, ``_memory`` and ``_slopes`` loops as Numba builds them here.

    gcc -O3 -march=native -ffp-contract=off -fno-trapping-math -S move_loop.c -o - | python3 count_loop.py
    python count_loop.py --numba

A loop is a backward jump to a label; a vector loop is one that uses ``ymm`` or ``zmm`` registers.
"""

from __future__ import annotations

import re
import sys


def vector_loops(asm: str) -> list[tuple[str, int]]:
    """(label, instructions) of every vector loop body in ``asm``."""
    lines = asm.splitlines()
    labels = {}
    for k, line in enumerate(lines):
        m = re.match(r"^(\.L\w+):", line)
        if m:
            labels[m.group(1)] = k
    loops = []
    for k, line in enumerate(lines):
        m = re.match(r"\s+j\w+\s+(\.L\w+)", line)
        if m and m.group(1) in labels and labels[m.group(1)] < k:
            body = [x for x in lines[labels[m.group(1)]:k + 1]
                    if x.startswith("\t") and not x.strip().startswith(".")]
            if any("ymm" in x or "zmm" in x for x in body):
                loops.append((m.group(1), len(body)))
    return loops


def numba_loops() -> dict[str, list[tuple[str, int]]]:
    import numpy as np
    from numba import njit

    from chuteflow.kernels import compiled as C

    opts = {"cache": False, "nogil": True, "error_model": "numpy"}

    @njit(**opts)
    def move(Zc, Bc, vx, vy, own, qb, kxb, kyb, tgt, lo, hi, alpha, beta, j, rlo, rhi, M, p):
        C._move(Zc, Bc, vx, vy, own, qb, kxb, kyb, tgt, lo, hi, alpha, beta, 0, False, j, rlo,
                rhi, M, p)

    @njit(**opts)
    def memory(vx, vy, sx, sy, lo, hi, key, base, keep, delta, body):
        C._memory(vx, vy, sx, sy, 0, lo, hi, key, base, keep, delta, body, True)

    @njit(**opts)
    def slopes(Zu, Zc, Zd, Su, Sc, Sd, sx, sy, lo, hi):
        return C._slopes(Zu, Zc, Zd, Su, Sc, Sd, sx, sy, 0, lo, hi, False)

    i, f, b = np.zeros(64, np.int64), np.zeros(64), np.zeros(64, np.bool_)
    move(i, i, f, f, i, i, i, i, i, 1, 60, 0.1, 0.5, 5, 0, 10, 15, 6)
    memory(f, f, i, i, 1, 60, np.uint64(3), 5, 0.5, 0.5, 0.1)
    slopes(i, i, i, b, b, b, i, i, 1, 60)
    return {fn.__name__: vector_loops(next(iter(fn.inspect_asm().values())))
            for fn in (move, memory, slopes)}


if __name__ == "__main__":
    if "--numba" in sys.argv:
        for name, loops in numba_loops().items():
            print(name, ", ".join(f"{n} instructions" for _, n in loops))
    else:
        for label, n in vector_loops(sys.stdin.read()):
            print(label, n, "instructions")
