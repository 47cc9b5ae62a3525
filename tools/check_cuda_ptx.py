"""Compile every CUDA kernel to PTX for a GPU without having one, and count fused multiply-adds.

The CUDA simulator that the tests use runs the kernels as Python: it never compiles them for a
GPU. This does, with NVIDIA's compiler (libNVVM and NVRTC, in the ``cuda`` extra's toolkit
wheels), for compute capability 9.0 (H100) unless told otherwise, and checks that each
kernel's PTX holds no ``fma`` (one rounding where the CPU does two: other bits). No GPU or
driver is needed::

    pip install -e '.[cuda]'
    python tools/check_cuda_ptx.py            # sm_90
    python tools/check_cuda_ptx.py 8 0        # sm_80

Exit 0 when every kernel compiled without fma. numba-cuda asks the driver for the current
device's compute capability while compiling the per-cell functions as device functions, so
this stands in a fixed one for that query (a numba-cuda internal; the check is a developer's
tool, not a test).
"""

from __future__ import annotations

import os
import sys
import types

os.environ["NUMBA_ENABLE_CUDASIM"] = "0"


def main(argv: list[str]) -> int:
    cc = (int(argv[0]), int(argv[1])) if len(argv) >= 2 else (9, 0)
    import numba.cuda.dispatcher as dispatcher
    from numba import cuda

    dispatcher.get_current_device = lambda: types.SimpleNamespace(compute_capability=cc)
    from chuteflow.kernels import cuda as ck

    bad = 0
    for name, (kernel, sig) in ck._SIGNATURES.items():
        with ck._no_fma():
            ptx, _ = cuda.compile_ptx(kernel.py_func, sig, cc=cc)
        fma = sum(line.strip().startswith("fma.") for line in ptx.splitlines())
        bad += fma
        print(f"{name:>10}: {len(ptx.splitlines()):6d} PTX lines, {fma} fma")
    print(f"check_cuda_ptx: sm_{cc[0]}{cc[1]}: {'ok' if not bad else 'FUSED MULTIPLY-ADDS FOUND'}")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
