/* The REACH -> HOLD hand-over rule (ffm_handover.h). */
#include "ffm_handover.h"

#include <math.h>
#include <stddef.h>

#include "ffm_linalg.h"
#include "ffm_obs_layout.h"

uint32_t ffm_handover_init(ffm_handover *h)
{
    if (h == NULL) return FFM_FAULT_NULL_ARG;
    h->d_m = FFM_HANDOVER_D_M;
    h->theta_rad = FFM_HANDOVER_THETA_RAD;
    h->handovers = 0;
    ffm_handover_reset(h);
    return 0;
}

uint32_t ffm_handover_init_rate(ffm_handover *h)
{
    const uint32_t faults = ffm_handover_init(h);
    return faults != 0 ? faults : ffm_handover_set(h, FFM_HANDOVER_RATE_D_M, FFM_HANDOVER_RATE_THETA_RAD);
}

uint32_t ffm_handover_set(ffm_handover *h, double d_m, double theta_rad)
{
    if (h == NULL) return FFM_FAULT_NULL_ARG;
    /* written so that NaN fails every comparison */
    if (!(d_m > 0.0 && d_m <= 1.0) || !(theta_rad > 0.0 && theta_rad <= FFM_PI)) return FFM_FAULT_INPUT_RANGE;
    h->d_m = d_m;
    h->theta_rad = theta_rad;
    return 0;
}

void ffm_handover_reset(ffm_handover *h)
{
    if (h == NULL) return;
    h->phase = FFM_HANDOVER_REACH;
    h->d = NAN;
    h->theta = NAN;
}

int ffm_handover_update(ffm_handover *h, const ffm_baseline_input *in)
{
    double e[3], r[3];
    int k;
    if (h == NULL || in == NULL) return -1;
    if (h->phase == FFM_HANDOVER_HOLD) return h->phase;
    for (k = 0; k < 3; k++) e[k] = in->target_pos[k] - in->ee_pos[k];
    ffm_rotation_error(r, in->target_quat, in->ee_quat);
    h->d = sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
    h->theta = sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2]);
    if (h->d <= h->d_m && h->theta <= h->theta_rad) {   /* NaN: false, the phase stays */
        h->phase = FFM_HANDOVER_HOLD;
        h->handovers++;
    }
    return h->phase;
}
size_t ffm_handover_size(void) { return sizeof(ffm_handover); }
