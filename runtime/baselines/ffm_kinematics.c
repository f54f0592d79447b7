#include "ffm_kinematics.h"

#include <stddef.h>
#include <string.h>

#define NJ FFM_NUM_JOINTS
#define NB FFM_NUM_BODIES
#define NU (6 + NJ)   /* generalized velocity u = [v0; w0; qd]: base-origin velocity and base rate in W, joint rates */

/* C99 has no _Static_assert: the 6x6 structs hold NJ columns only while the arm has six joints. */
typedef char ffm_kinematics_six_joints[(NJ == 6) ? 1 : -1];

void ffm_forward_kinematics(ffm_fk *out, const ffm_robot_model *m, const double base_pos[3],
                            const double base_quat[4], const double q[NJ])
{
    int i, j;
    for (i = 0; i < 3; i++) out->pos[0][i] = base_pos[i];
    ffm_quat_to_m3(&out->rot[0], base_quat);
    for (j = 0; j < NJ; j++) {
        /* child = parent * T(joint_xyz, joint_rot) * Rot(axis, q_j) */
        ffm_mat3 fixed, turn;
        double offset[3];
        ffm_m3_mul(&fixed, &out->rot[j], &m->joint_rot[j]);
        ffm_m3_axis_angle(&turn, m->joint_axis[j], q[j]);
        ffm_m3_mul(&out->rot[j + 1], &fixed, &turn);
        ffm_m3_vec(offset, &out->rot[j], m->joint_xyz[j]);
        for (i = 0; i < 3; i++) out->pos[j + 1][i] = out->pos[j][i] + offset[i];
        /* the axis is fixed in the child frame, and Rot(axis, q) leaves it where it is */
        ffm_m3_vec(out->axis[j], &out->rot[j + 1], m->joint_axis[j]);
    }
    for (j = 0; j < NB; j++) {
        double c[3];
        ffm_m3_vec(c, &out->rot[j], m->com[j]);
        for (i = 0; i < 3; i++) out->com[j][i] = out->pos[j][i] + c[i];
    }
    {
        double t[3];
        ffm_m3_vec(t, &out->rot[NB - 1], m->tcp_xyz);
        for (i = 0; i < 3; i++) out->tcp_pos[i] = out->pos[NB - 1][i] + t[i];
        ffm_m3_mul(&out->tcp_rot, &out->rot[NB - 1], &m->tcp_rot);
        ffm_m3_to_quat(out->tcp_quat, &out->tcp_rot);
    }
}

void ffm_fixed_base_jacobian(ffm_mat6 *out, const ffm_fk *fk)
{
    int i, j;
    for (j = 0; j < NJ; j++) {
        double r[3], v[3];
        for (i = 0; i < 3; i++) r[i] = fk->tcp_pos[i] - fk->pos[j + 1][i];
        ffm_v3_cross(v, fk->axis[j], r);
        for (i = 0; i < 3; i++) {
            out->m[i][j] = v[i];
            out->m[3 + i][j] = fk->axis[j][i];
        }
    }
}

/* Jacobians of one body's centre-of-mass velocity and angular velocity with respect to u, 3 x NU each. */
typedef struct {
    double jv[3][NU];
    double jw[3][NU];
} body_jacobian;

static void body_jacobians(body_jacobian *out, const ffm_fk *fk, int b)
{
    double r[3];
    int i, j;
    memset(out, 0, sizeof *out);
    for (i = 0; i < 3; i++) r[i] = fk->com[b][i] - fk->pos[0][i];
    /* the base moves every body rigidly: v0 + w0 x r = v0 - [r]x w0 */
    for (i = 0; i < 3; i++) {
        out->jv[i][i] = 1.0;
        out->jw[i][3 + i] = 1.0;
    }
    out->jv[0][4] = r[2];  out->jv[0][5] = -r[1];
    out->jv[1][3] = -r[2]; out->jv[1][5] = r[0];
    out->jv[2][3] = r[1];  out->jv[2][4] = -r[0];
    /* joint j moves body j + 1 and every body after it */
    for (j = 0; j + 1 <= b; j++) {
        double d[3], v[3];
        for (i = 0; i < 3; i++) d[i] = fk->com[b][i] - fk->pos[j + 1][i];
        ffm_v3_cross(v, fk->axis[j], d);
        for (i = 0; i < 3; i++) {
            out->jv[i][6 + j] = v[i];
            out->jw[i][6 + j] = fk->axis[j][i];
        }
    }
}

/* The NU x NU mass matrix in u: kinetic energy T = 1/2 u^T H u = the sum over bodies of
 * 1/2 m |jv u|^2 + 1/2 (jw u)^T I_W (jw u), I_W the body's inertia about its centre of mass, in W. */
typedef struct {
    double m[NU][NU];
} mass_matrix_nu;

static void mass_matrix(mass_matrix_nu *h, const ffm_robot_model *m, const ffm_fk *fk)
{
    int b, i, j, k;
    memset(h, 0, sizeof *h);
    for (b = 0; b < NB; b++) {
        body_jacobian bj;
        ffm_mat3 iw;
        double ijw[3][NU];
        body_jacobians(&bj, fk, b);
        ffm_m3_congruence(&iw, &fk->rot[b], &m->inertia[b]);
        for (i = 0; i < 3; i++)
            for (k = 0; k < NU; k++)
                ijw[i][k] = iw.m[i][0] * bj.jw[0][k] + iw.m[i][1] * bj.jw[1][k] + iw.m[i][2] * bj.jw[2][k];
        for (j = 0; j < NU; j++)
            for (k = 0; k < NU; k++) {
                double s = 0.0;
                for (i = 0; i < 3; i++) s += m->mass[b] * bj.jv[i][j] * bj.jv[i][k] + bj.jw[i][j] * ijw[i][k];
                h->m[j][k] += s;
            }
    }
}

int ffm_free_floating(ffm_free_floating_dyn *out, const ffm_robot_model *m, const ffm_fk *fk)
{
    mass_matrix_nu h;
    ffm_mat6 hbb, x, jm;
    ffm_lu6 lu;
    double r[3];
    int i, j, k;
    mass_matrix(&h, m, fk);
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) hbb.m[i][j] = h.m[i][j];
    if (ffm_lu6_factor(&lu, &hbb) != 0) return -1;
    /* X = H_bb^-1 H_bm: the base twist per unit joint rate that keeps the base's generalized momentum zero.
     * That momentum is [P; L about the base origin], an invertible transform of the paper's [P; L] (Eq. 8),
     * so X is M_b^-1 M_m of Eq. 9: the same zero-momentum condition. */
    for (j = 0; j < NJ; j++) {
        double col[6];
        for (i = 0; i < 6; i++) col[i] = h.m[i][6 + j];
        ffm_lu6_solve(col, &lu, col);
        for (i = 0; i < 6; i++) {
            x.m[i][j] = col[i];
            out->base_twist.m[i][j] = -col[i];
        }
    }
    /* J_g = J_m - J_b X, J_b = [I, -[p_tcp - p0]x; 0, I] (Eq. 3, 4): the base's share of the TCP twist */
    ffm_fixed_base_jacobian(&jm, fk);
    for (i = 0; i < 3; i++) r[i] = fk->tcp_pos[i] - fk->pos[0][i];
    for (j = 0; j < NJ; j++) {
        const double v0[3] = {x.m[0][j], x.m[1][j], x.m[2][j]}, w0[3] = {x.m[3][j], x.m[4][j], x.m[5][j]};
        double wr[3];
        ffm_v3_cross(wr, w0, r);
        for (i = 0; i < 3; i++) {
            out->jg.m[i][j] = jm.m[i][j] - (v0[i] + wr[i]);
            out->jg.m[3 + i][j] = jm.m[3 + i][j] - w0[i];
        }
    }
    /* H* = H_mm - H_bm^T X, the Schur complement; symmetric in exact arithmetic, made so in floating point */
    for (i = 0; i < NJ; i++)
        for (j = 0; j < NJ; j++) {
            double s = h.m[6 + i][6 + j];
            for (k = 0; k < 6; k++) s -= h.m[k][6 + i] * x.m[k][j];
            out->h_free.m[i][j] = s;
            out->h_fixed.m[i][j] = h.m[6 + i][6 + j];
        }
    for (i = 0; i < NJ; i++)
        for (j = i + 1; j < NJ; j++) {
            const double s = 0.5 * (out->h_free.m[i][j] + out->h_free.m[j][i]);
            out->h_free.m[i][j] = s;
            out->h_free.m[j][i] = s;
        }
    return 0;
}

int ffm_kin_tcp_pose(double tcp_pos[3], double tcp_quat[4], const ffm_robot_model *m, const double base_pos[3],
                     const double base_quat[4], const double q[NJ])
{
    ffm_fk fk;
    if (!tcp_pos || !tcp_quat || !m || !base_pos || !base_quat || !q) return -1;
    ffm_forward_kinematics(&fk, m, base_pos, base_quat, q);
    memcpy(tcp_pos, fk.tcp_pos, sizeof fk.tcp_pos);
    memcpy(tcp_quat, fk.tcp_quat, sizeof fk.tcp_quat);
    return 0;
}

int ffm_kin_free_floating(double jg[36], double h_free[36], double h_fixed[36], const ffm_robot_model *m,
                          const double base_pos[3], const double base_quat[4], const double q[NJ])
{
    ffm_fk fk;
    ffm_free_floating_dyn d;
    int i, j;
    if (!jg || !h_free || !h_fixed || !m || !base_pos || !base_quat || !q) return -1;
    ffm_forward_kinematics(&fk, m, base_pos, base_quat, q);
    if (ffm_free_floating(&d, m, &fk) != 0) return -1;
    for (i = 0; i < 6; i++)
        for (j = 0; j < 6; j++) {
            jg[6 * i + j] = d.jg.m[i][j];
            h_free[6 * i + j] = d.h_free.m[i][j];
            h_fixed[6 * i + j] = d.h_fixed.m[i][j];
        }
    return 0;
}

int ffm_kin_base_twist(double base_twist[36], const ffm_robot_model *m, const double base_pos[3],
                       const double base_quat[4], const double q[NJ])
{
    ffm_fk fk;
    ffm_free_floating_dyn d;
    int i, j;
    if (!base_twist || !m || !base_pos || !base_quat || !q) return -1;
    ffm_forward_kinematics(&fk, m, base_pos, base_quat, q);
    if (ffm_free_floating(&d, m, &fk) != 0) return -1;
    for (i = 0; i < 6; i++)
        for (j = 0; j < NJ; j++) base_twist[6 * i + j] = d.base_twist.m[i][j];
    return 0;
}
