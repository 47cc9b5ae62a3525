"""Benchmark suite of the step: compiled kernel, reference, vectorised NumPy, memory bandwidth.

    python benchmarks/bench_step.py            # full suite, 128x128 ... 4096x4096 (several minutes)
    python benchmarks/bench_step.py --quick    # kernel and reference at 256x256 and 1024x1024 (< 1 min)

Everything is measured in one run, so the ratios hold even on a shared, noisy machine; each
timing is the best of a few repetitions. It prints a table and writes JSON (``--json``).
Not part of the test-suite: run it by hand.

Columns: cell-updates per second (``Mcu/s``), the ratio to the NumPy step at the same size and
rules (``xNumPy``), the bytes of state traffic per cell-update the roofline assumes (``B/cu``),
the fraction of that roofline reached (``roof``: rate * B/cu / measured bandwidth of the same
thread count), and the bytes the kernel holds per cell (state + its own buffers).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numba
import numpy as np
from numba import njit, prange

from chuteflow.config import load_config
from chuteflow.kernels import compiled
from chuteflow.kernels.numpy_step import numpy_advance
from chuteflow.kernels.reference import reference_step
from chuteflow.model import Model

sys.path.insert(0, str(Path(__file__).resolve().parent))
from table import best_of, shortfall  # noqa: E402

# state traffic of one cell-update, as stored: height read + written (16), base read (8),
# solid read (1), velocity memory vx, vy read + written (32). Row buffers stay in cache.
BYTES_PER_CELL = 57
STATE_BYTES_PER_CELL = 8 + 8 + 1 + 8 + 8  # height, base, solid, vx, vy held

# the synchronous update: the one that runs on threads and that the NumPy yardstick implements;
# the default sequential update is measured beside it (impl "sequential", one thread)
COMMON = ["initial.kind=fourier", "initial.depth=10", "initial.fourier_amplitude=4", "rules.beta=0.5",
          "rules.update=synchronous"]
RULES = {
    "plain": ["rules.nu=1.0", "rules.delta=0.0", "rules.g0=3"],
    "visc_noise": ["rules.nu=0.5", "rules.delta=0.5", "rules.g0=1"],
    "rough": ["rules.nu=0.5", "rules.delta=0.5", "rules.g0=1", "rules.rough_bottom=true"],
    "obstacles": ["rules.nu=0.5", "rules.delta=0.5", "rules.g0=1", "boundary.left=wall_friction",
                  "boundary.right=no_slip", "rules.wall_friction=0.2", "boundary.top=inflow_depth",
                  "boundary.bottom=free_outflow", "obstacle.kind=wedge"],
}


def config(n: int, rules: str, ny: int | None = None, extra: tuple[str, ...] = ()):
    ov = [f"grid.nx={n}", f"grid.ny={ny or n}", *COMMON, *RULES[rules], *extra]
    if rules == "obstacles":
        ov += [f"obstacle.length={max(4, (ny or n) // 4)}", f"obstacle.width={max(4, n // 5)}"]
    return load_config(None, overrides=ov)


# ---------------------------------------------------------------- memory bandwidth (STREAM-like)
@njit(parallel=True, cache=True)
def _triad(a, b, c, s):
    for i in prange(a.shape[0]):
        a[i] = b[i] + s * c[i]


@njit(parallel=True, cache=True)
def _copy(a, b):
    for i in prange(a.shape[0]):
        a[i] = b[i]


@njit(parallel=True, cache=True)
def _update(a, b, s):
    for i in prange(a.shape[0]):
        a[i] = a[i] + s * b[i]


def bandwidth(threads: int, n: int, reps: int) -> dict:
    """GB/s of copy and triad (STREAM counting: 16 and 24 B per element) and of an in-place
    update ``a += s*b`` (24 B per element, the kernel's pattern: read, then write the same line)."""
    numba.set_num_threads(threads)
    a, b, c = np.ones(n), np.ones(n), np.ones(n)
    _triad(a, b, c, 0.5), _copy(a, b), _update(a, b, 0.5)
    out = {
        "copy": 16 * n / best_of(lambda: _copy(a, b), reps) / 1e9,
        "triad": 24 * n / best_of(lambda: _triad(a, b, c, 0.5), reps) / 1e9,
        "update": 24 * n / best_of(lambda: _update(a, b, 0.5), reps) / 1e9,
    }
    out["roofline_bw"] = max(out["triad"], out["update"])
    return out


# ---------------------------------------------------------------- the implementations
def bench_compiled(cfg, threads: int, steps: int, reps: int) -> dict:
    numba.set_num_threads(threads)
    m = Model(cfg)
    s = m.state
    fp, ip = m.params.packed()
    step = [0]

    def go(k):
        compiled.advance(s.height, s.base, s.solid, s.vx, s.vy, s.inflow_memory, step[0], k, fp, ip)
        step[0] += k

    go(2)  # compile / load the cache, settle the window
    dt = best_of(lambda: go(steps), reps)
    ny, nx = cfg.grid.ny, cfg.grid.nx
    lay = dict(compiled.last_layout)
    held = STATE_BYTES_PER_CELL + lay["held_bytes"] / (ny * nx)
    return {"rate": ny * nx * steps / dt, "seconds": dt, "steps": steps, "held_bytes_per_cell": held,
            "bands": lay["bands"], "window": lay["window"], "workers": lay["workers"],
            "spilled_per_cell_update": lay["spilled"] / (ny * nx * steps)}


def bench_numpy(cfg, steps: int, reps: int) -> dict:
    m = Model(cfg)
    s = m.state
    p = m.params
    dt = best_of(lambda: numpy_advance(s.height, s.base, s.solid, s.vx, s.vy, s.inflow_memory, 0, steps, p), reps)
    return {"rate": cfg.grid.ny * cfg.grid.nx * steps / dt, "seconds": dt, "steps": steps}


def bench_reference(cfg, steps: int) -> dict:
    m = Model(cfg)
    s = m.state
    t = time.perf_counter()
    for k in range(steps):
        reference_step(s.height, s.base, s.solid, s.vx, s.vy, s.inflow_memory, k, m.params)
    dt = time.perf_counter() - t
    return {"rate": cfg.grid.ny * cfg.grid.nx * steps / dt, "seconds": dt, "steps": steps}


def startup() -> dict:
    """Seconds from starting a fresh Python process to the end of its first step (cache warm),
    and for the CLI's ``chuteflow run`` of a small case."""
    code = textwrap.dedent("""
        import time; t0 = time.perf_counter()
        from chuteflow.config import load_config
        from chuteflow.model import Model
        m = Model(load_config(None, overrides=["grid.nx=64", "grid.ny=64"]))
        m.step(1)
        print(time.perf_counter() - t0)
    """)
    runs = []
    for _ in range(2):  # the first may fill the cache
        t = time.perf_counter()
        r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        wall = time.perf_counter() - t
        first = float(r.stdout.strip().splitlines()[-1]) if r.returncode == 0 else float("nan")
        runs.append({"process_wall_s": wall, "import_to_first_step_s": first})
    return {"first": runs[0], "second": runs[1]}


# ---------------------------------------------------------------- the run
def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="256 and 1024 only, visc_noise rules (< 1 min)")
    ap.add_argument("--sizes", type=int, nargs="*", help="square grid sizes (default 128 ... 4096)")
    ap.add_argument("--rules", nargs="*", choices=sorted(RULES), help="rule sets (default: all)")
    ap.add_argument("--threads", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--reps", type=int, default=3)
    # the default is not the tracked results.json: a run here never overwrites the published table
    ap.add_argument("--json", type=Path, default=Path("bench-results.json"),
                    help="where to write the results (default: ./bench-results.json)")
    ap.add_argument("--no-paper", action="store_true", help="skip the paper's largest case (310x200, 17,300 steps)")
    ap.add_argument("--target-rounds", type=int, default=None,
                    help="extra rounds, spread over the run, of the rows the targets use and of the "
                         "bandwidth (default 3; 0 in --quick)")
    ap.add_argument("--overwrite", action="store_true", help="replace an existing --json file")
    a = ap.parse_args(argv)
    from chuteflow.errors import ChuteflowError
    from chuteflow.io.safety import check_target

    try:  # the chuteflow rule for what a writer may replace, checked before the long run
        check_target(a.json, overwrite=a.overwrite, what="--json", directory=False)
    except ChuteflowError as exc:
        print(f"bench_step: error: {exc}", file=sys.stderr)
        return 2
    quick = a.quick
    sizes = a.sizes or ([256, 1024] if quick else [128, 256, 512, 1024, 2048, 4096])
    rules = a.rules or (["visc_noise"] if quick else list(RULES))
    threads = [t for t in a.threads if t <= numba.config.NUMBA_NUM_THREADS]
    reps = 2 if quick else a.reps
    cells_per_timing = 1e8 if quick else 2.5e8

    info = {"python": sys.version.split()[0], "numba": numba.__version__, "numpy": np.__version__,
            "machine": platform.processor() or platform.machine(), "cpus": os.cpu_count(),
            "command": " ".join([Path(sys.argv[0]).name, *(argv if argv is not None else sys.argv[1:])]),
            "date": time.strftime("%Y-%m-%d %H:%M:%S"), "loadavg_start": os.getloadavg()}
    try:
        info["cpu"] = next(line.split(":", 1)[1].strip() for line in open("/proc/cpuinfo") if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    print(f"# chuteflow step benchmark  {info['date']}  {info.get('cpu', '')}  cpus={info['cpus']}  numba {info['numba']}")
    bw_n = 1 << 26  # 3 x 512 MB: beyond the last-level cache
    bw = {t: bandwidth(t, bw_n, reps) for t in threads}
    for t, b in bw.items():
        print(f"# bandwidth {t} thread(s): copy {b['copy']:.1f}  triad {b['triad']:.1f}  in-place update {b['update']:.1f} GB/s"
              f"  -> roofline {b['roofline_bw'] * 1e9 / BYTES_PER_CELL / 1e6:.0f} Mcu/s at {BYTES_PER_CELL} B/cu")
    rows = []
    hdr = f"{'size':>10} {'rules':>11} {'impl':>10} {'thr':>3} {'Mcu/s':>9} {'xNumPy':>7} {'B/cu':>5} {'roof':>6} {'held B/cell':>11}"
    print(hdr)
    print("-" * len(hdr))

    def emit(row):
        rows.append(row)
        r = row["rate"] / 1e6
        x = f"{row['x_numpy']:.1f}" if row.get("x_numpy") else ""
        roof = f"{row['roofline_fraction']:.0%}" if row.get("roofline_fraction") else ""
        bpc = f"{BYTES_PER_CELL}" if row["impl"] in ("compiled", "sequential") else ""
        held = f"{row['held_bytes_per_cell']:.1f}" if row.get("held_bytes_per_cell") else ""
        print(f"{row['size']:>10} {row['rules']:>11} {row['impl']:>10} {row.get('threads', 1):>3} {r:>9.2f} {x:>7} "
              f"{bpc:>5} {roof:>6} {held:>11}", flush=True)

    for n in sizes:
        for rs in rules:
            cfg = config(n, rs)
            size = f"{n}x{n}"
            np_steps = max(1, int((3e6 if quick else 1e7) / (n * n)))
            ref = bench_numpy(cfg, np_steps, 1 if n >= 2048 else reps)
            emit({"size": size, "rules": rs, "impl": "numpy", "threads": 1, **ref})
            if n <= (1024 if quick else 256) and (rs == "visc_noise" or not quick):
                r = bench_reference(cfg, 1)
                emit({"size": size, "rules": rs, "impl": "reference", "threads": 1, **r,
                      "x_numpy": r["rate"] / ref["rate"]})
            steps = max(2, int(cells_per_timing / (n * n)))
            for t in threads:
                r = bench_compiled(cfg, t, steps, reps)
                r["x_numpy"] = r["rate"] / ref["rate"]
                r["roofline_fraction"] = r["rate"] * BYTES_PER_CELL / (bw[t]["roofline_bw"] * 1e9)
                emit({"size": size, "rules": rs, "impl": "compiled", "threads": t, **r})
            if n <= 1024:  # the default update, in scan order on one thread (about 10x slower)
                r = bench_compiled(config(n, rs, extra=("rules.update=sequential",)), 1, max(2, steps // 8), reps)
                r["x_numpy"] = r["rate"] / ref["rate"]
                r["roofline_fraction"] = r["rate"] * BYTES_PER_CELL / (bw[1]["roofline_bw"] * 1e9) if 1 in bw else None
                emit({"size": size, "rules": rs, "impl": "sequential", "threads": 1, **r})
    rounds = a.target_rounds if a.target_rounds is not None else (0 if quick else 3)
    if rounds > 0:
        remeasure_targets(rows, bw, threads, rounds, reps, cells_per_timing)
    paper = None
    if not quick and not a.no_paper:
        cfg = config(200, "visc_noise", ny=310)
        numba.set_num_threads(max(threads))
        m = Model(cfg)
        m.step(2)
        t0 = time.perf_counter()
        m.step(17300)
        paper = {"size": "310x200", "steps": 17300, "seconds": time.perf_counter() - t0, "threads": max(threads)}
        print(f"# paper's largest case 310x200 (ny x nx), 17,300 steps, visc_noise, {paper['threads']} threads: {paper['seconds']:.2f} s")
        m = Model(config(200, "visc_noise", ny=310, extra=("rules.update=sequential",)))
        m.step(2)
        t0 = time.perf_counter()
        m.step(17300)
        paper["sequential_seconds"] = time.perf_counter() - t0
        print(f"# the same under the default sequential update, 1 thread: {paper['sequential_seconds']:.2f} s")
    st = startup()
    print(f"# start-up (cache warm): fresh process to end of first step {st['second']['import_to_first_step_s']:.2f} s "
          f"(process wall {st['second']['process_wall_s']:.2f} s; first run {st['first']['process_wall_s']:.2f} s)")
    info["loadavg_end"] = os.getloadavg()
    print(f"# load average (1, 5, 15 min) at start {info['loadavg_start']}, at end {info['loadavg_end']} "
          f"on {info['cpus']} cpus: other work on the machine shares these cores")
    targets = check_targets(rows, bw)
    json_out = {"info": info, "bytes_per_cell_update": BYTES_PER_CELL, "bandwidth_GBps": bw, "rows": rows,
                "paper_case": paper, "startup": st, "targets": targets}
    check_target(a.json, overwrite=a.overwrite, what="--json", directory=False)
    tmp = a.json.with_name(f".{a.json.name}.tmp")
    tmp.write_text(json.dumps(json_out, indent=1, default=float))
    os.replace(tmp, a.json)
    print(f"# wrote {a.json}")
    return 0


def remeasure_targets(rows, bw, threads, rounds, reps, cells_per_timing) -> None:
    """Measure the rows the targets use (visc_noise at 1024x1024 and 4096x4096, every thread
    count) and the bandwidth again, ``rounds`` times, interleaved, and keep the best of all
    samples. On a shared machine a busy minute lowers whatever runs in it (above all the
    2-thread rows, whose threads meet once per step); the best of samples spread over several
    minutes is the machine's rate, and every sample is kept in the JSON (``rate_samples``) and
    printed."""
    targets = [r for r in rows if r["impl"] == "compiled" and r["rules"] == "visc_noise"
               and r["size"] in ("1024x1024", "4096x4096")]
    if not targets:
        return
    for r in targets:
        r.setdefault("rate_samples", [r["rate"]])
    for t in threads:
        bw[t].setdefault("roofline_bw_samples", [bw[t]["roofline_bw"]])
    for k in range(rounds):
        for t in threads:
            b = bandwidth(t, 1 << 26, reps)
            bw[t]["roofline_bw_samples"].append(b["roofline_bw"])
        for r in targets:
            n = int(r["size"].split("x")[0])
            steps = max(2, int(cells_per_timing / (n * n)))
            r["rate_samples"].append(bench_compiled(config(n, "visc_noise"), r["threads"], steps, reps)["rate"])
    for t in threads:
        bw[t]["roofline_bw"] = max(bw[t]["roofline_bw_samples"])
    for r in targets:
        best = max(r["rate_samples"])
        numpy_rate = r["rate"] / r["x_numpy"]
        r["rate"] = best
        r["x_numpy"] = best / numpy_rate
        r["roofline_fraction"] = best * BYTES_PER_CELL / (bw[r["threads"]]["roofline_bw"] * 1e9)
        samples = ", ".join(f"{x / 1e6:.0f}" for x in r["rate_samples"])
        print(f"# re-measured {r['size']} visc_noise {r['threads']} thread(s), Mcu/s: {samples}; best {best / 1e6:.1f}")
    for t in threads:
        samples = ", ".join(f"{x:.1f}" for x in bw[t]["roofline_bw_samples"])
        print(f"# re-measured bandwidth {t} thread(s), GB/s: {samples}; best {bw[t]['roofline_bw']:.1f}")


def _find(rows, size, rules, impl, threads=1):
    for r in rows:
        if r["size"] == size and r["rules"] == rules and r["impl"] == impl and r.get("threads", 1) == threads:
            return r
    return None


def check_targets(rows, bw) -> list:
    """The targets of the performance issue, each MET or MISSED by how much."""
    out = []

    def verdict(name, value, goal, unit=""):
        ok = value >= goal
        msg = "MET" if ok else f"MISSED by {shortfall(value, goal)}"
        out.append({"target": name, "value": value, "goal": goal, "met": ok})
        print(f"# target {name}: {value:.3g}{unit} vs {goal:.3g}{unit}  {msg}")

    k2 = _find(rows, "1024x1024", "visc_noise", "compiled", 2)
    k1 = _find(rows, "1024x1024", "visc_noise", "compiled", 1)
    if k2:
        verdict("1024^2 visc+noise, 2 threads, Mcu/s", k2["rate"] / 1e6, 400.0)
        verdict("1024^2 visc+noise, 2 threads, x NumPy", k2["x_numpy"], 20.0)
    if k1 and k2:
        verdict("1024^2 visc+noise, 2 threads / 1 thread", k2["rate"] / k1["rate"], 1.7)
    b2 = _find(rows, "4096x4096", "visc_noise", "compiled", 2)
    b1 = _find(rows, "4096x4096", "visc_noise", "compiled", 1)
    if b2:
        verdict("4096^2 visc+noise, 2 threads, fraction of roofline", b2["roofline_fraction"], 0.5)
        print(f"# memory held at 4096^2: {b2['held_bytes_per_cell']:.1f} B/cell "
              f"({STATE_BYTES_PER_CELL} of state, {b2['held_bytes_per_cell'] - STATE_BYTES_PER_CELL:.2f} of kernel buffers)")
    if b1 and b2:
        verdict("4096^2 visc+noise, 2 threads / 1 thread", b2["rate"] / b1["rate"], 1.7)
    return out


if __name__ == "__main__":
    raise SystemExit(main())
