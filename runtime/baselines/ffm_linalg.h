/* Small fixed-size linear algebra for the baselines, by hand: 3-vectors, 3x3 rotations, unit quaternions
 * (w, x, y, z) and 6x6 LU with partial pivoting. Output argument first; an output may not alias an input
 * unless the function says so. No heap, no globals, libm only.
 *
 * Matrices are structs, m[row][column]: C99 cannot pass a double[3][3] to a const double[3][3] parameter,
 * and a struct states its shape wherever it goes. */
#ifndef FFM_LINALG_H
#define FFM_LINALG_H

typedef struct {
    double m[3][3];
} ffm_mat3;

typedef struct {
    double m[6][6];
} ffm_mat6;

void ffm_v3_cross(double out[3], const double a[3], const double b[3]);
double ffm_v3_dot(const double a[3], const double b[3]);
double ffm_v3_norm(const double a[3]);
void ffm_m3_mul(ffm_mat3 *out, const ffm_mat3 *a, const ffm_mat3 *b);           /* out = a b */
void ffm_m3_vec(double out[3], const ffm_mat3 *a, const double v[3]);           /* out = a v */
/* out = R I R^T: an inertia tensor given in a body frame, expressed in the frame R maps into. */
void ffm_m3_congruence(ffm_mat3 *out, const ffm_mat3 *r, const ffm_mat3 *inertia);
void ffm_m3_axis_angle(ffm_mat3 *out, const double unit_axis[3], double angle);  /* Rodrigues */

/* Rotation matrix of a unit quaternion (w, x, y, z): the rotation it maps body coordinates with. */
void ffm_quat_to_m3(ffm_mat3 *out, const double q[4]);
/* Quaternion of a rotation matrix, sign-fixed to w >= 0 (as the simulator publishes them). */
void ffm_m3_to_quat(double out[4], const ffm_mat3 *r);
void ffm_quat_mul(double out[4], const double a[4], const double b[4]);
/* Rotation vector, in the frame both are given in, that turns orientation q into q_target: the axis of
 * q_target q^-1 times its angle in [0, pi] (ffsim.rotation_error in the Python binding). */
void ffm_rotation_error(double out[3], const double q_target[4], const double q[4]);

/* LU factorization with partial (row) pivoting, P A = L U, L unit lower, both packed in lu. */
typedef struct {
    double lu[6][6];
    int perm[6];        /* row i of P A is row perm[i] of A */
} ffm_lu6;

/* Returns 0, or -1 when a pivot is not finite or not above 1e-13 times the largest abs(a_ij): singular to
 * working precision, so nothing solved with it could be trusted. */
int ffm_lu6_factor(ffm_lu6 *out, const ffm_mat6 *a);
/* x = A^-1 b with the factorization of A; x and b may be the same array. */
void ffm_lu6_solve(double x[6], const ffm_lu6 *lu, const double b[6]);

#endif
