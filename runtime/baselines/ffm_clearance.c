#include "ffm_clearance.h"

#include <math.h>
#include <string.h>

#define NB FFM_NUM_BODIES

static double clamp01(double t) { return t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t); }

static double dist3(const double a[3], const double b[3])
{
    const double d[3] = {a[0] - b[0], a[1] - b[1], a[2] - b[2]};
    return ffm_v3_norm(d);
}

/* geometry.hpp point_segment_distance */
static double point_segment(const double p[3], const double a[3], const double b[3])
{
    const double ab[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ap[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]};
    const double len2 = ffm_v3_dot(ab, ab);
    const double t = len2 > 0.0 ? clamp01(ffm_v3_dot(ap, ab) / len2) : 0.0;
    const double c[3] = {a[0] + t * ab[0], a[1] + t * ab[1], a[2] + t * ab[2]};
    return dist3(c, p);
}

/* geometry.hpp segment_segment_distance (Ericson, Real-Time Collision Detection, 5.1.9) */
static double segment_segment(const double p1[3], const double q1[3], const double p2[3], const double q2[3])
{
    const double d1[3] = {q1[0] - p1[0], q1[1] - p1[1], q1[2] - p1[2]};
    const double d2[3] = {q2[0] - p2[0], q2[1] - p2[1], q2[2] - p2[2]};
    const double r[3] = {p1[0] - p2[0], p1[1] - p2[1], p1[2] - p2[2]};
    const double a = ffm_v3_dot(d1, d1), e = ffm_v3_dot(d2, d2), f = ffm_v3_dot(d2, r);
    const double eps = 1e-18;
    double s = 0.0, t = 0.0, c1[3], c2[3];
    int i;
    if (a <= eps && e <= eps) return ffm_v3_norm(r);
    if (a <= eps) {
        t = clamp01(f / e);
    } else {
        const double c = ffm_v3_dot(d1, r);
        if (e <= eps) {
            s = clamp01(-c / a);
        } else {
            const double b = ffm_v3_dot(d1, d2), denom = a * e - b * b;
            s = denom > eps ? clamp01((b * f - c * e) / denom) : 0.0;
            t = (b * s + f) / e;
            if (t < 0.0) {
                t = 0.0;
                s = clamp01(-c / a);
            } else if (t > 1.0) {
                t = 1.0;
                s = clamp01((b - c) / a);
            }
        }
    }
    for (i = 0; i < 3; i++) {
        c1[i] = p1[i] + d1[i] * s;
        c2[i] = p2[i] + d2[i] * t;
    }
    return dist3(c1, c2);
}

typedef struct {
    double centre[3];     /* W */
    ffm_mat3 rot;         /* W <- box */
    double half[3];
} box_world;

/* geometry.hpp point_box_distance: 0 inside */
static double point_box(const double p[3], const box_world *b)
{
    const double d[3] = {p[0] - b->centre[0], p[1] - b->centre[1], p[2] - b->centre[2]};
    double s = 0.0;
    int i;
    for (i = 0; i < 3; i++) {
        /* the box frame coordinate: column i of rot dotted with d */
        const double local = b->rot.m[0][i] * d[0] + b->rot.m[1][i] * d[1] + b->rot.m[2][i] * d[2];
        const double out = fabs(local) - b->half[i];
        if (out > 0.0) s += out * out;
    }
    return sqrt(s);
}

static double point_box_at(const double a[3], const double b[3], double t, const box_world *box)
{
    const double p[3] = {a[0] + t * (b[0] - a[0]), a[1] + t * (b[1] - a[1]), a[2] + t * (b[2] - a[2])};
    return point_box(p, box);
}

/* geometry.hpp segment_box_distance: the point-box distance is convex along the segment, so a
 * golden-section search (60 iterations: the interval below 1e-12) finds its minimum; the same steps. */
static double segment_box(const double a[3], const double b[3], const box_world *box)
{
    const double inv_phi = 0.6180339887498949;
    double lo = 0.0, hi = 1.0, x1, x2, f1, f2, m;
    int i;
    x1 = hi - inv_phi * (hi - lo);
    x2 = lo + inv_phi * (hi - lo);
    f1 = point_box_at(a, b, x1, box);
    f2 = point_box_at(a, b, x2, box);
    for (i = 0; i < 60; i++) {
        if (f1 <= f2) {
            hi = x2;
            x2 = x1;
            f2 = f1;
            x1 = hi - inv_phi * (hi - lo);
            f1 = point_box_at(a, b, x1, box);
        } else {
            lo = x1;
            x1 = x2;
            f1 = f2;
            x2 = lo + inv_phi * (hi - lo);
            f2 = point_box_at(a, b, x2, box);
        }
    }
    m = fmin(point_box_at(a, b, 0.0, box), point_box_at(a, b, 1.0, box));
    return fmin(m, fmin(f1, f2));
}

void ffm_clearance_compute(ffm_clearances *out, const ffm_robot_model *m, const ffm_fk *fk,
                           const double obstacle_pos[3], double obstacle_radius)
{
    double p0[NB][3], p1[NB][3], off[3];
    box_world box;
    int b, i, k;
    memset(p0, 0, sizeof p0);
    memset(p1, 0, sizeof p1);
    for (b = 1; b < NB; b++) {
        double v0[3], v1[3];
        ffm_m3_vec(v0, &fk->rot[b], m->capsule_p0[b]);
        ffm_m3_vec(v1, &fk->rot[b], m->capsule_p1[b]);
        for (i = 0; i < 3; i++) {
            p0[b][i] = fk->pos[b][i] + v0[i];
            p1[b][i] = fk->pos[b][i] + v1[i];
        }
    }
    box.rot = fk->rot[0];
    ffm_m3_vec(off, &fk->rot[0], m->base_box_centre);
    for (i = 0; i < 3; i++) {
        box.centre[i] = fk->pos[0][i] + off[i];
        box.half[i] = m->base_box_half[i];
    }
    out->self_min = INFINITY;
    /* the model's pairs (the simulator's, generated): no rule of which pairs count is written here */
    for (k = 0; k < FFM_NUM_SELF_PAIRS; k++) {
        const int pa = m->self_pair[k][0], pb = m->self_pair[k][1];
        double d;
        if (pa < 0 || pa >= pb || pb >= NB)
            d = -INFINITY;   /* not two bodies of this chain: unmeasurable, so it reads as a collision */
        else if (pa == 0)
            d = segment_box(p0[pb], p1[pb], &box) - m->capsule_radius[pb];
        else
            d = segment_segment(p0[pa], p1[pa], p0[pb], p1[pb]) - m->capsule_radius[pa] - m->capsule_radius[pb];
        out->self_pairs[k] = d;
        if (d < out->self_min) out->self_min = d;
    }
    out->obstacle[0] = point_box(obstacle_pos, &box) - obstacle_radius;
    for (b = 1; b < NB; b++)
        out->obstacle[b] = point_segment(obstacle_pos, p0[b], p1[b]) - m->capsule_radius[b] - obstacle_radius;
}

int ffm_clearance_at(double obstacle[NB], double self_pairs[FFM_NUM_SELF_PAIRS], const ffm_robot_model *m,
                     const double base_pos[3], const double base_quat[4], const double q[FFM_NUM_JOINTS],
                     const double obstacle_pos[3], double obstacle_radius)
{
    ffm_fk fk;
    ffm_clearances c;
    if (!obstacle || !self_pairs || !m || !base_pos || !base_quat || !q || !obstacle_pos) return -1;
    ffm_forward_kinematics(&fk, m, base_pos, base_quat, q);
    ffm_clearance_compute(&c, m, &fk, obstacle_pos, obstacle_radius);
    memcpy(obstacle, c.obstacle, sizeof c.obstacle);
    memcpy(self_pairs, c.self_pairs, sizeof c.self_pairs);
    return 0;
}
