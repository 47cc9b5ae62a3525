"""What the two-thread kernel loses to its own parallel structure, on this machine.

    python benchmarks/scaling.py                  # 4096x4096, visc_noise, 3 rounds
    python benchmarks/scaling.py --size 1024 --rounds 5

Two threads on a 2-core machine share more than the kernel's work: the cores' common resources,
main memory, and whatever else the host runs. To separate what the kernel's bands, barrier and
merge cost from what the machine costs, each round times, one after the other:

1. one process stepping the grid on one thread (the machine's one-core rate);
2. two independent such processes at once, each on the whole grid (the machine's two-core rate,
   with no synchronisation at all: the most any two-thread kernel could reach);
3. one process stepping the grid on two threads (the kernel).

It prints each round and the best of each; ``kernel / independent`` is the share of the
machine's two-core rate the kernel reaches. Every process reports its own rate (best of
``--reps`` timings of enough steps for ``--cells`` cell-updates).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _one(size: int, rules: str, threads: int, reps: int, cells: float) -> float:
    """Rate of this process (M cell-updates/s): ``reps`` timings, the best."""
    sys.path.insert(0, str(HERE))
    from bench_step import bench_compiled, config

    steps = max(2, int(cells // (size * size)))
    return bench_compiled(config(size, rules), threads, steps, reps)["rate"] / 1e6


def _spawn(a, threads: int) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, __file__, "--child", "--size", str(a.size), "--rules", a.rules,
         "--threads", str(threads), "--reps", str(a.reps), "--cells", str(a.cells)],
        stdout=subprocess.PIPE, text=True)


def _rate(p: subprocess.Popen) -> float:
    out, _ = p.communicate()
    if p.returncode != 0:
        raise SystemExit(f"error: a benchmark process failed (exit {p.returncode})")
    return float(out.split()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--rules", default="visc_noise",
                    choices=["plain", "visc_noise", "rough", "obstacles"])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--cells", type=float, default=2e8, help="cell-updates per timing")
    ap.add_argument("--threads", type=int, default=1, help=argparse.SUPPRESS)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.child:
        print(f"{_one(a.size, a.rules, a.threads, a.reps, a.cells):.3f}")
        return 0
    best = {"one": 0.0, "independent": 0.0, "kernel": 0.0}
    print(f"# {a.size}x{a.size} {a.rules}, M cell-updates/s")
    print(f"{'round':>5} {'1 process, 1 thread':>20} {'2 processes, 1 thread each':>27} "
          f"{'1 process, 2 threads':>21}")
    for r in range(a.rounds):
        one = _rate(_spawn(a, 1))
        pair = [_spawn(a, 1), _spawn(a, 1)]
        both = [_rate(p) for p in pair]
        kernel = _rate(_spawn(a, 2))
        print(f"{r + 1:>5} {one:>20.0f} {both[0]:>13.0f} + {both[1]:<4.0f} = {sum(both):<5.0f} "
              f"{kernel:>20.0f}")
        best["one"] = max(best["one"], one)
        best["independent"] = max(best["independent"], sum(both))
        best["kernel"] = max(best["kernel"], kernel)
    print(f"# best: one core {best['one']:.0f}, two independent processes {best['independent']:.0f}, "
          f"two-thread kernel {best['kernel']:.0f}")
    print(f"# two cores / one core: machine {best['independent'] / best['one']:.2f}, "
          f"kernel {best['kernel'] / best['one']:.2f}; kernel / independent "
          f"{best['kernel'] / best['independent']:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
