/* ffm_update: the DDPG update of training/stacked.py (agent.update = "native"), one learner at a time, in C++
 * over oneDNN matmul primitives created once per shape. Plain C ABI, loaded by training/native_update.py.
 *
 * The algorithm and the buffers are training/stacked.py's (make_update): flat fp32 rows of parameters laid out by
 * stacked.layout() (each tensor at a 16-float boundary), Adam's m and v rows beside them, and in bf16 mode the
 * bf16 copies of the four networks that the GEMMs read. This file owns no weights: the caller's nn.Modules view
 * the same rows, so checkpoints, the exporter and --resume do not change. Why it exists: inside the compiled
 * graph the 17 oneDNN calls of an update cost twice oneDNN's own execution time (docs/training.md, session 6's
 * profile); here each GEMM is one primitive execute on memory the primitive already knows the layout of.
 *
 * Threads: every GEMM runs on the calling thread (the OpenMP team of oneDNN is set to 1 at each step): the other
 * core belongs to the simulators. One ffm_update must not be stepped from two threads at once (its scratch is
 * its own); distinct ffm_update objects are independent.
 */
#ifndef FFM_UPDATE_H
#define FFM_UPDATE_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FFM_UPDATE_ABI_VERSION 1

/* The shapes: one learner. offsets: the float offset of each tensor in its network's row, in
 * nn.Module.parameters() order: l1.weight (h1 x in), l1.bias, l2.weight (h2 x h1), l2.bias, l3.weight (out x h2),
 * l3.bias; in = obs_dim for the actor, obs_dim + act_dim for the critic; out = act_dim for the actor, 1 for the
 * critic. */
typedef struct {
    int32_t abi_version;          /* FFM_UPDATE_ABI_VERSION */
    int32_t obs_dim, act_dim;     /* 1..4096 each */
    int32_t hidden1, hidden2;     /* 1..8192 each */
    int32_t batch;                /* 1..65536 */
    int32_t bf16;                 /* 1: GEMM operands are the bf16 copies; 0: the fp32 masters */
    int32_t actor_offsets[6];
    int32_t actor_row;            /* floats in an actor row (n_a) */
    int32_t critic_offsets[6];
    int32_t critic_row;           /* n_c */
    float gamma, tau, pre_tanh_l2;
} ffm_update_shape;

/* One step's inputs and buffers (all row-major, fp32 unless said). Everything is read or written in place. */
typedef struct {
    const float *obs, *act, *rew, *next_obs, *done;   /* (B, obs), (B, act), (B), (B, obs), (B) */
    const float *mean_a, *std_a, *mean_c, *std_c;     /* (obs) each: the actor's and the critic's normalization */
    float actor_step_size, actor_bc2_sqrt;            /* stacked.adam_scalars() of the actor's coming step */
    float critic_step_size, critic_bc2_sqrt;          /* ... of the critic's */
    float *actor, *critic, *actor_target, *critic_target;   /* fp32 master rows (n_a, n_c, n_a, n_c) */
    float *actor_m, *actor_v, *critic_m, *critic_v;          /* Adam state rows */
    uint16_t *actor_low, *critic_low, *actor_target_low, *critic_target_low;  /* bf16 rows; NULL when bf16 = 0 */
    int32_t actor_step;           /* 0: critic warm-up (actor and its target held) */
    float critic_loss, actor_loss;   /* out; actor_loss NaN in warm-up */
} ffm_update_io;

typedef struct ffm_update ffm_update;

/* NULL on a bad shape or when oneDNN cannot build a primitive; then err (err_len bytes) says why. */
ffm_update *ffm_update_create(const ffm_update_shape *shape, char *err, size_t err_len);
void ffm_update_destroy(ffm_update *u);
/* 0 on success; non-zero (and ffm_update_error says why) on a NULL buffer or a oneDNN failure. */
int ffm_update_step(ffm_update *u, ffm_update_io *io);
/* io[0..n) in order, as n calls of ffm_update_step (one call from Python for the n updates owed after an
 * environment step: the learner thread needs the GIL once, not n times); stops at the first failure. */
int ffm_update_steps(ffm_update *u, ffm_update_io *io, int n);
const char *ffm_update_error(const ffm_update *u);
/* The oneDNN implementation name of the largest forward GEMM (e.g. "brg:avx512_core_amx_bf16"). */
const char *ffm_update_gemm_impl(const ffm_update *u);
int ffm_update_abi_version(void);
/* sizeof the two structs, and the offset of each field in declaration order (index 0..count-1; -1 past the end):
 * training/native_update.py checks its ctypes mirror against them at load. */
size_t ffm_update_shape_size(void);
size_t ffm_update_io_size(void);
long ffm_update_shape_offset(int field);
long ffm_update_io_offset(int field);

#ifdef __cplusplus
}
#endif
#endif
