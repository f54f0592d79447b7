/* The actor MLP: obs -> normalize -> Linear -> ReLU -> Linear -> ReLU -> Linear -> tanh -> action in [-1, 1].
 * Weights are input-major ("transposed" from PyTorch's [out][in]): w[i][j] connects input i to output j,
 * so each layer is a sequence of axpy updates over contiguous rows, which compilers vectorize. */
#ifndef FFM_MLP_H
#define FFM_MLP_H

#include <stdint.h>

/* Largest shapes the caller-owned workspace holds. The contract shape is 43-400-300-6. */
#define FFM_MLP_MAX_IN  43
#define FFM_MLP_MAX_H1  400
#define FFM_MLP_MAX_H2  300
#define FFM_MLP_MAX_OUT 6

typedef struct {
    int n_in;
    int n_h1;
    int n_h2;
    int n_out;
    const float *obs_mean;     /* [n_in] */
    const float *obs_std;      /* [n_in], > 0: x_norm = (obs - mean) / std, exactly as the PyTorch actor */
    const float *w1;           /* [n_in][n_h1] */
    const float *b1;           /* [n_h1] */
    const float *w2;           /* [n_h1][n_h2] */
    const float *b2;           /* [n_h2] */
    const float *w3;           /* [n_h2][n_out] */
    const float *b3;           /* [n_out] */
    const float *action_scale; /* [n_out], torque bound of each joint (Nm) */
} ffm_mlp;

/* Activations live here, not on the stack: the caller decides where the 3.4 KiB go. */
typedef struct {
    float x[FFM_MLP_MAX_IN];   /* normalized observation */
    float h1[FFM_MLP_MAX_H1];
    float h2[FFM_MLP_MAX_H2];
    int16_t hq[FFM_MLP_MAX_H1]; /* the int8 build's quantized layer-2 input, 0..255 (ffm_mlp_q8.h); unused by fp32 */
} ffm_mlp_workspace;

/* out[d] = b[d] + sum_i x[i] * w[i][d]   (x: [n], w: [n][d], out: [d]) */
void ffm_linear(float *out, const float *x, const float *w, const float *b, int n, int d);
void ffm_relu(float *x, int n);
/* tanh computed by the core (no libm tanhf: libms differ in the last bit), correctly rounded. */
float ffm_tanhf(float xf);
/* action[n_out] = tanh(MLP(normalize(obs))). Returns 0, or FFM_FAULT_NULL_ARG / FFM_FAULT_POLICY_SHAPE
 * (then action is left untouched: the caller owns the safe-action decision). */
uint32_t ffm_mlp_forward(float *action, const ffm_mlp *m, const float *obs, ffm_mlp_workspace *ws);

#endif
