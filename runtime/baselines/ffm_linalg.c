#include "ffm_linalg.h"

#include <math.h>

void ffm_v3_cross(double out[3], const double a[3], const double b[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

double ffm_v3_dot(const double a[3], const double b[3]) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

double ffm_v3_norm(const double a[3]) { return sqrt(ffm_v3_dot(a, a)); }

void ffm_m3_mul(ffm_mat3 *out, const ffm_mat3 *a, const ffm_mat3 *b)
{
    int i, j;
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            out->m[i][j] = a->m[i][0] * b->m[0][j] + a->m[i][1] * b->m[1][j] + a->m[i][2] * b->m[2][j];
}

void ffm_m3_vec(double out[3], const ffm_mat3 *a, const double v[3])
{
    int i;
    for (i = 0; i < 3; i++) out[i] = a->m[i][0] * v[0] + a->m[i][1] * v[1] + a->m[i][2] * v[2];
}

void ffm_m3_congruence(ffm_mat3 *out, const ffm_mat3 *r, const ffm_mat3 *inertia)
{
    ffm_mat3 ri;
    int i, j;
    ffm_m3_mul(&ri, r, inertia);
    for (i = 0; i < 3; i++)
        for (j = 0; j < 3; j++)
            out->m[i][j] = ri.m[i][0] * r->m[j][0] + ri.m[i][1] * r->m[j][1] + ri.m[i][2] * r->m[j][2];
}

void ffm_m3_axis_angle(ffm_mat3 *out, const double u[3], double angle)
{
    const double c = cos(angle), s = sin(angle), t = 1.0 - c;
    out->m[0][0] = c + u[0] * u[0] * t;
    out->m[0][1] = u[0] * u[1] * t - u[2] * s;
    out->m[0][2] = u[0] * u[2] * t + u[1] * s;
    out->m[1][0] = u[1] * u[0] * t + u[2] * s;
    out->m[1][1] = c + u[1] * u[1] * t;
    out->m[1][2] = u[1] * u[2] * t - u[0] * s;
    out->m[2][0] = u[2] * u[0] * t - u[1] * s;
    out->m[2][1] = u[2] * u[1] * t + u[0] * s;
    out->m[2][2] = c + u[2] * u[2] * t;
}

void ffm_quat_to_m3(ffm_mat3 *out, const double q[4])
{
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    out->m[0][0] = 1.0 - 2.0 * (y * y + z * z);
    out->m[0][1] = 2.0 * (x * y - w * z);
    out->m[0][2] = 2.0 * (x * z + w * y);
    out->m[1][0] = 2.0 * (x * y + w * z);
    out->m[1][1] = 1.0 - 2.0 * (x * x + z * z);
    out->m[1][2] = 2.0 * (y * z - w * x);
    out->m[2][0] = 2.0 * (x * z - w * y);
    out->m[2][1] = 2.0 * (y * z + w * x);
    out->m[2][2] = 1.0 - 2.0 * (x * x + y * y);
}

void ffm_m3_to_quat(double out[4], const ffm_mat3 *rot)
{
    const double (*r)[3] = rot->m;
    /* Shepperd: take the square root of the largest of 1 + trace and 1 + 2 r_ii - trace, so that the
     * division below is by a number of order one (no cancellation near 180 degree rotations). */
    const double tr = r[0][0] + r[1][1] + r[2][2];
    double t;
    if (tr > 0.0) {
        t = sqrt(tr + 1.0);
        out[0] = 0.5 * t;
        t = 0.5 / t;
        out[1] = (r[2][1] - r[1][2]) * t;
        out[2] = (r[0][2] - r[2][0]) * t;
        out[3] = (r[1][0] - r[0][1]) * t;
    } else {
        int a = 0, b, c;
        if (r[1][1] > r[0][0]) a = 1;
        if (r[2][2] > r[a][a]) a = 2;
        b = (a + 1) % 3;
        c = (a + 2) % 3;
        t = sqrt(r[a][a] - r[b][b] - r[c][c] + 1.0);
        out[1 + a] = 0.5 * t;
        t = 0.5 / t;
        out[0] = (r[c][b] - r[b][c]) * t;
        out[1 + b] = (r[b][a] + r[a][b]) * t;
        out[1 + c] = (r[c][a] + r[a][c]) * t;
    }
    if (out[0] < 0.0) {
        int i;
        for (i = 0; i < 4; i++) out[i] = -out[i];
    }
}

void ffm_quat_mul(double out[4], const double a[4], const double b[4])
{
    out[0] = a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3];
    out[1] = a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2];
    out[2] = a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1];
    out[3] = a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0];
}

void ffm_rotation_error(double out[3], const double q_target[4], const double q[4])
{
    const double q_conj[4] = {q[0], -q[1], -q[2], -q[3]};
    double e[4], s, k;
    int i;
    ffm_quat_mul(e, q_target, q_conj);
    if (e[0] < 0.0)   /* e and -e are one rotation: take the short way round */
        for (i = 0; i < 4; i++) e[i] = -e[i];
    s = sqrt(e[1] * e[1] + e[2] * e[2] + e[3] * e[3]);
    k = s < 1e-12 ? 0.0 : 2.0 * atan2(s, e[0]) / s;
    for (i = 0; i < 3; i++) out[i] = k * e[1 + i];
}

int ffm_lu6_factor(ffm_lu6 *out, const ffm_mat6 *mat)
{
    const double (*a)[6] = mat->m;
    double scale = 0.0;
    int i, j, k;
    for (i = 0; i < 6; i++) {
        out->perm[i] = i;
        for (j = 0; j < 6; j++) {
            out->lu[i][j] = a[i][j];
            if (!(fabs(a[i][j]) <= scale)) scale = fabs(a[i][j]);   /* NaN lands here too */
        }
    }
    if (!isfinite(scale) || scale == 0.0) return -1;
    for (k = 0; k < 6; k++) {
        int p = k;
        for (i = k + 1; i < 6; i++)
            if (fabs(out->lu[i][k]) > fabs(out->lu[p][k])) p = i;
        if (!(fabs(out->lu[p][k]) > 1e-13 * scale)) return -1;
        if (p != k) {
            int t = out->perm[k];
            out->perm[k] = out->perm[p];
            out->perm[p] = t;
            for (j = 0; j < 6; j++) {
                double v = out->lu[k][j];
                out->lu[k][j] = out->lu[p][j];
                out->lu[p][j] = v;
            }
        }
        for (i = k + 1; i < 6; i++) {
            double f = out->lu[i][k] / out->lu[k][k];
            out->lu[i][k] = f;
            for (j = k + 1; j < 6; j++) out->lu[i][j] -= f * out->lu[k][j];
        }
    }
    return 0;
}

void ffm_lu6_solve(double x[6], const ffm_lu6 *lu, const double b[6])
{
    double y[6] = {0};
    int i, j;
    for (i = 0; i < 6; i++) {           /* L y = P b */
        double s = b[lu->perm[i]];
        for (j = 0; j < i; j++) s -= lu->lu[i][j] * y[j];
        y[i] = s;
    }
    for (i = 5; i >= 0; i--) {          /* U x = y */
        double s = y[i];
        for (j = i + 1; j < 6; j++) s -= lu->lu[i][j] * x[j];
        x[i] = s / lu->lu[i][i];
    }
}
