/* The int8 build of the actor (runtime/README.md, "int8"): the same 43-400-300-6 MLP with
 *   layer 1: fp32, as in the fp32 build (ffm_linear): 12 % of the weights; its input, the normalized
 *            observation, has outliers a per-vector int8 scale crushes, and int8 weights with fp32
 *            activations cost 6.2 us here against 1.3 us (the int8 -> float conversions);
 *   layer 2: int8 weights (per-row scale) x 8-bit activations (the ReLU output, one dynamic scale per
 *            vector), exact int32 accumulation, then one fp32 rescale and the fp32 bias: 86 % of the weights;
 *   layer 3: fp32 (ffm_linear): 1,800 weights, but the most sensitive layer.
 * Every float operation has a fixed order and no contraction, and the integer sums are exact, so the int8
 * build is bit-identical across compilers, levels and targets like the fp32 one (make check-bits). */
#ifndef FFM_MLP_Q8_H
#define FFM_MLP_Q8_H

#include <stdint.h>
#include "ffm_mlp.h"

/* Version of the int8 header format (FFM_POLICY_Q8_VERSION in an int8 header must equal it). */
#define FFM_MLP_Q8_VERSION 1

typedef struct {
    int version;              /* FFM_POLICY_Q8_VERSION of the header */
    const int8_t *w2q;        /* [n_h2][n_h1], output-major (l2.weight's own layout): row j feeds output j */
    const float *w2_scale;    /* [n_h2], finite and > 0: w2[j][i] = w2q[j][i] * w2_scale[j] */
} ffm_mlp_q8;

/* x[i] >= 0 (a ReLU output) -> xq[i] = round(x[i] / sx) in 0..255 (8 bits, kept in an int16) with sx = max(x) / 255 (*sx = 0 when
 * every x is 0). Rounds half up; a non-finite max gives sx = Inf and xq all 0, which the output guard sees. */
void ffm_q8_quantize_relu(int16_t *xq, float *sx, const float *x, int n);
/* out[j] = (float)(sum_i xq[i] * q[j][i]) * (sx * s[j]) + b[j]: q [d][n] int8 output-major, exact int32
 * sums (n <= 400: |sum| <= 400 * 255 * 127 < 2^24, so the float conversion is exact too). */
void ffm_q8_linear_w8a8(float *out, const int16_t *xq, float sx, const int8_t *q, const float *s, const float *b,
                        int n, int d);
/* action[n_out] = tanh(MLP(normalize(obs))) with the layers above. m holds the dims, obs_mean, obs_std,
 * w1, b1, b2, w3, b3 (m->w2 is not read); q layer 2's int8 weights and scales. Returns 0, or
 * FFM_FAULT_NULL_ARG / FFM_FAULT_POLICY_SHAPE, or FFM_FAULT_OUTPUT_NONFINITE when layer 1's output is not
 * finite (the ReLU would hide a NaN, and an Inf would reach the quantizer); action is then untouched. */
uint32_t ffm_mlp_q8_forward(float *action, const ffm_mlp *m, const ffm_mlp_q8 *q, const float *obs,
                            ffm_mlp_workspace *ws);

#endif
