/* The move loop of the compiled kernel (chuteflow.kernels.compiled._move, rounding = trunc,
 * stalled_memory = keep) written in C, to see whether another compiler makes it shorter.
 * Not used by chuteflow. Count the instructions of its vector loop with
 *
 *     gcc -O3 -march=native -ffp-contract=off -fno-trapping-math -S move_loop.c -o - \
 *         | python3 count_loop.py
 *
 * and compare with Numba's loop (python count_loop.py --numba). On the project's machine
 * (gcc 12.2, AVX-512 on 256-bit registers) GCC's loop has 66 instructions per 4 cells and
 * Numba/LLVM's 54: the kernel is bound by the instructions the step needs, not by the compiler.
 */
#include <stdint.h>
#include <math.h>

#define HOP_CAP 1.0e12
#define SCALE 16777216.0 /* 2**FRAC_BITS */

static inline int64_t hop(double x)
{
    x = x > HOP_CAP ? HOP_CAP : x;
    x = x < -HOP_CAP ? -HOP_CAP : x;
    return (int64_t)x;
}

void move(const int64_t *restrict Zc, const int64_t *restrict Bc, const double *restrict vx,
          const double *restrict vy, int64_t *restrict own, int64_t *restrict qb,
          int64_t *restrict kxb, int64_t *restrict kyb, int64_t *restrict tgt, int64_t lo,
          int64_t hi, double alpha, double beta, int64_t j, int64_t rlo, int64_t rhi, int64_t M,
          int64_t pshift, int64_t nx)
{
    for (int64_t i = lo; i < hi; i++) {
        double wx = vx[i], wy = vy[i];
        int64_t mat = Zc[i] - Bc[i];
        int64_t left = own[i];
        int64_t kx = hop(beta * wx), ky = hop(beta * wy);
        double a = alpha * (fabs(wx) + fabs(wy)) * SCALE;
        int64_t amt = a >= (double)mat ? mat : (int64_t)a;
        int move = ((kx != 0) | (ky != 0)) & (amt > 0);
        amt = move ? amt : 0;
        qb[i] = amt;
        own[i] = left - amt;
        kx = move ? kx : 0;
        ky = move ? ky : 0;
        kxb[i] = kx;
        kyb[i] = ky;
        int64_t ty = j + ky, tx = i + kx;
        int ok = ((uint64_t)(ty - rlo) < (uint64_t)(rhi - rlo)) & ((uint64_t)tx < (uint64_t)nx);
        tgt[i] = ok ? (((ty & M) << pshift) + tx) : -1;
    }
}
