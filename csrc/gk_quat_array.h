/* Batch quaternion kernels over flat float64 arrays (the array API of gimbalkit.quat).
 *
 * Layout: quaternions are rows of 4 doubles (w, x, y, z), vectors rows of 3, matrices
 * rows of 9 (row-major 3x3), angle triples rows of 3. Every input of a binary kernel
 * takes a row step in doubles: its row size for an array of n rows, or 0 to reuse one
 * row for all n (numpy broadcasting of a single quaternion).
 *
 * A kernel never allocates. It returns GK_OK, or GK_NOT_FINITE when an input held NaN
 * or infinity, or GK_ZERO_NORM when a quaternion that must be read as a rotation had
 * zero norm; the output is then incomplete and the caller reports the error (the
 * Python layer re-runs its own validation for the message that names the argument).
 */
#ifndef GK_QUAT_ARRAY_H
#define GK_QUAT_ARRAY_H

#include <stddef.h>

typedef enum {
    GK_OK = 0,
    GK_NOT_FINITE = 1,
    GK_ZERO_NORM = 2
} GkStatus;

/* out[i] = p[i] * q[i] (Hamilton product). */
GkStatus gk_multiply_array(const double *p, size_t p_step, const double *q, size_t q_step,
                           double *out, size_t n);

/* out[i] = q[i] v[i] q[i]^-1 (any non-zero q). */
GkStatus gk_rotate_array(const double *q, size_t q_step, const double *v, size_t v_step,
                         double *out, size_t n);

/* Shortest-arc slerp of q0[i] to q1[i] at t[i] (any non-zero inputs), with the
 * normalised-lerp fallback below `nlerp_threshold` rad apart. */
GkStatus gk_slerp_array(const double *q0, size_t q0_step, const double *q1, size_t q1_step,
                        const double *t, size_t t_step, double nlerp_threshold,
                        double *out, size_t n);

/* Rotation matrices (rows of 9) of non-zero quaternions. */
GkStatus gk_to_matrix_array(const double *q, double *out, size_t n);

/* Unit quaternions (w >= 0) of rotation matrices, Shepperd/Markley largest pivot. */
GkStatus gk_from_matrix_array(const double *m, double *out, size_t n);

/* Euler sequence in product order: axes[0..2] in {0, 1, 2} (x, y, z), intrinsic 1 or 0
 * (see gimbalkit/quat/_euler.py: intrinsic "ABC" is e_A(a) e_B(b) e_C(c), extrinsic "abc"
 * is e_c(c) e_b(b) e_a(a), and axes are then listed in product order). */
typedef struct {
    int axes[3];
    int intrinsic;
} GkEulerSequence;

/* Unit quaternions from angle triples given in the sequence's order; `scale` is
 * 0.5 (radians) or 0.5 * pi / 180 (degrees): the factor to half angles. */
GkStatus gk_from_euler_array(GkEulerSequence seq, const double *angles, double scale,
                             double *out, size_t n);

/* Angle triples of non-zero quaternions; at gimbal lock (middle angle within
 * `tolerance` rad of its singular value) the third angle is 0 and *n_locked counts
 * the row. `unit` multiplies the result (1 or 180 / pi). */
GkStatus gk_to_euler_array(GkEulerSequence seq, const double *q, double tolerance, double unit,
                           double *out, size_t n, size_t *n_locked);

#endif /* GK_QUAT_ARRAY_H */
