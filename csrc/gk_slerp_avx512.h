/* The batch slerp's first pass (see gk_quat_array.c), in two builds: the portable loop
 * that gcc vectorises for any target, and on x86-64 an AVX-512 one written with
 * intrinsics, chosen at run time when the CPU has AVX-512F.
 *
 * Both return, for a block of rows, the same flags and the same rows to redo (t exactly 0
 * or 1, nlerp rows, extreme norms); the rows they compute differ by an ulp or two (the
 * AVX-512 pass fuses multiply-adds and forms the norms from |q1 +- q0|^2), and each row's
 * bits still depend only on that row. */
#ifndef GK_SLERP_AVX512_H
#define GK_SLERP_AVX512_H

#include <stddef.h>

typedef struct {
    unsigned bad, zero, irregular, nonunit;
} GkSlerpFlags;

#if defined(__GNUC__) && defined(__x86_64__)
#define GK_HAVE_SLERP_AVX512 1

/* 1 when the AVX-512 pass runs: the CPU has AVX-512F and it is not switched off. */
int gk_slerp_avx512_active(void);

/* Switch the AVX-512 pass off (0) or back on (1) where the CPU has it (tests and
 * benchmarks compare the two); returns gk_slerp_avx512_active(). */
int gk_slerp_avx512_select(int on);

/* Pass 1 over rows [0, n), n <= GK_SLERP_BLOCK: q0 and q1 rows `s0`, `s1` doubles apart
 * (4, or 0 for one row reused), t `st` apart (1 or 0). Writes every row of `out` and
 * irr[i] = 1.0 for the rows the caller must redo (0.0 otherwise). `nonunit` is unused. */
GkSlerpFlags gk_slerp_fast_avx512(const double *q0, size_t s0, const double *q1, size_t s1,
                                  const double *t, size_t st, double threshold, double *out,
                                  double *irr, size_t n);
#else
#define GK_HAVE_SLERP_AVX512 0
#endif

#define GK_SLERP_BLOCK 256

#endif /* GK_SLERP_AVX512_H */
