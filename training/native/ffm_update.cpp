// ffm_update.cpp: the DDPG update of training/stacked.py's make_update (agent.update = "native"), for one learner,
// as oneDNN matmul primitives (created once) and plain loops. The header says what it is and why; the order of
// the operations below is make_update's, line for line, so the two can be read side by side.
//
// Numerics, bf16 mode: GEMM operands are bf16 (the caller's cached copies, or activations this file rounds to
// bf16 with round-to-nearest-even, as torch does), accumulation and everything else fp32. Where the compiled
// graph rounds a GEMM's product to bf16 and then adds the bias, the primitive here adds the bias and the ReLU
// in fp32 before its one rounding: the two differ in the last bf16 bit, within what
// tests/training/test_native_update.py bounds. fp32 mode: every GEMM in fp32; the test holds it to the
// autograd update (the paper's algorithm) within the bound the graph update meets.
#include "ffm_update.h"

#include <oneapi/dnnl/dnnl.hpp>
#include <omp.h>
#include <xmmintrin.h>

#include <cmath>
#include <cstddef>
#include <cstring>
#include <new>
#include <string>
#include <type_traits>
#include <vector>

namespace {

using dnnl::memory;
using Dt = memory::data_type;

constexpr float kBeta1 = 0.9f, kBeta2 = 0.999f, kEps = 1e-8f;   // torch.optim.Adam's defaults (stacked.py)
// (1 - beta) as torch computes them: the Python float difference, then rounded to fp32 as the scalar operand
const float kOneMinusBeta1 = static_cast<float>(1.0 - 0.9);
const float kOneMinusBeta2 = static_cast<float>(1.0 - 0.999);

inline float bf16_to_float(uint16_t h) {
    uint32_t u = static_cast<uint32_t>(h) << 16;
    float f;
    std::memcpy(&f, &u, sizeof f);
    return f;
}

// torch's c10::BFloat16 rounding: to nearest, ties to even; NaN to the canonical quiet NaN. Branch-free, so the
// loops that call it vectorize.
inline uint16_t float_to_bf16(float f) {
    uint32_t u;
    std::memcpy(&u, &f, sizeof u);
    const uint32_t rounded = (u + 0x7fffu + ((u >> 16) & 1u)) >> 16;
    return static_cast<uint16_t>((u & 0x7fffffffu) > 0x7f800000u ? 0x7fc0u : rounded);
}

inline float to_f(float x) { return x; }
inline float to_f(uint16_t x) { return bf16_to_float(x); }
template <class L> inline L from_f(float x);
template <> inline float from_f<float>(float x) { return x; }
template <> inline uint16_t from_f<uint16_t>(float x) { return float_to_bf16(x); }

// sum_j x[j] w[j] in fp32, 16 partial sums (the compiler vectorizes the lanes; a plain loop would not be
// reassociated without -ffast-math, which this file does not use)
template <class X, class W> float dot(const X *x, const W *w, int n) {
    float acc[16] = {0};
    int j = 0;
    for (; j + 16 <= n; j += 16)
        for (int k = 0; k < 16; k++) acc[k] += to_f(x[j + k]) * to_f(w[j + k]);
    float s = 0.f;
    for (int k = 0; k < 16; k++) s += acc[k];
    for (; j < n; j++) s += to_f(x[j]) * to_f(w[j]);
    return s;
}

// One GEMM shape: C (M x N) = A (M x K) B (K x N) [+ bias, ReLU], its layouts fixed at creation; the data
// pointers are handed over at each call (set_data_handle on memories created without one).
struct Gemm {
    dnnl::matmul prim;
    memory a, b, c, bias;
    bool has_bias = false;
    std::string impl;

    void run(dnnl::stream &strm, const void *A, const void *B, void *C, const void *bias_ptr = nullptr) {
        a.set_data_handle(const_cast<void *>(A));
        b.set_data_handle(const_cast<void *>(B));
        c.set_data_handle(C);
        dnnl_exec_arg_t args[4] = {{DNNL_ARG_SRC, a.get()}, {DNNL_ARG_WEIGHTS, b.get()}, {DNNL_ARG_DST, c.get()},
                                   {DNNL_ARG_BIAS, nullptr}};
        int n = 3;
        if (has_bias) {
            bias.set_data_handle(const_cast<void *>(bias_ptr));
            args[3].memory = bias.get();
            n = 4;
        }
        dnnl::error::wrap_c_api(dnnl_primitive_execute(prim.get(), strm.get(), n, args), "matmul execute");
    }
};

// a_t: A is stored transposed (K x M, row-major); b_t: B is stored transposed (N x K, row-major: a weight matrix)
Gemm make_gemm(const dnnl::engine &eng, int M, int K, int N, bool a_t, bool b_t, Dt in_dt, Dt out_dt,
               bool bias_relu) {
    const memory::dim m = M, k = K, n = N;
    memory::desc ad({m, k}, in_dt, a_t ? memory::dims{1, m} : memory::dims{k, 1});
    memory::desc bd({k, n}, in_dt, b_t ? memory::dims{1, k} : memory::dims{n, 1});
    memory::desc cd({m, n}, out_dt, memory::dims{n, 1});
    memory::desc biasd({1, n}, in_dt, memory::dims{n, 1});
    dnnl::primitive_attr attr;
    if (bias_relu) {
        dnnl::post_ops po;
        po.append_eltwise(1.f, dnnl::algorithm::eltwise_relu, 0.f, 0.f);
        attr.set_post_ops(po);
    }
    dnnl::matmul::desc md = bias_relu ? dnnl::matmul::desc(ad, bd, biasd, cd) : dnnl::matmul::desc(ad, bd, cd);
    dnnl::matmul::primitive_desc pd(md, attr, eng);
    Gemm g;
    g.prim = dnnl::matmul(pd);
    g.a = memory(ad, eng, DNNL_MEMORY_NONE);
    g.b = memory(bd, eng, DNNL_MEMORY_NONE);
    g.c = memory(cd, eng, DNNL_MEMORY_NONE);
    if (bias_relu) {
        g.bias = memory(biasd, eng, DNNL_MEMORY_NONE);
        g.has_bias = true;
    }
    g.impl = pd.impl_info_str();
    return g;
}

}  // namespace

struct ffm_update {
    ffm_update_shape s;
    dnnl::engine eng;
    dnnl::stream strm;
    // forward (bias and ReLU fused, output in the GEMM dtype): layer 1 of the actor (obs -> h1) and of the critic
    // (obs + act -> h1); layer 2 of either (h1 -> h2)
    Gemm fwd1_actor, fwd1_critic, fwd2;
    // backward, fp32 out: the input gradient through layer 2 (h2 -> h1) and through the critic's layer 1
    // (h1 -> obs + act); the weight gradients of the layers 1 and 2
    Gemm back2, back1_critic, wgrad1_actor, wgrad1_critic, wgrad2;
    std::vector<uint8_t> low_scratch;   // activations in the GEMM dtype
    std::vector<float> f32_scratch;
    std::string err;
};

namespace {

// Scratch of one step, carved from the object's two buffers (sizes fixed by the shape).
template <class L> struct Scratch {
    L *x_actor, *x_critic, *xn_actor, *xn_critic, *x_actor_critic;           // inputs (B x obs, B x (obs + act))
    L *tz1, *tz2, *th1, *th2, *h1, *h2, *d2, *d1, *z1, *z2, *g1, *g2, *e2, *e1, *dz2, *dz1;   // B x h1 | h2
    float *tmp_h1, *tmp_in, *row, *a_next, *u3, *a, *du3, *y, *dq, *grad_actor, *grad_critic;
};

size_t low_count(const ffm_update_shape &s) {
    const size_t B = s.batch, O = s.obs_dim, IC = s.obs_dim + s.act_dim, H1 = s.hidden1, H2 = s.hidden2;
    return B * (2 * O + 3 * IC) + B * H1 * 8 + B * H2 * 8;
}

size_t f32_count(const ffm_update_shape &s) {
    const size_t B = s.batch, IC = s.obs_dim + s.act_dim, H1 = s.hidden1, A = s.act_dim;
    return B * H1 + B * IC + static_cast<size_t>(s.hidden2) + 4 * B * A + 2 * B + static_cast<size_t>(s.actor_row) +
           s.critic_row;
}

template <class L> Scratch<L> carve(ffm_update *u) {
    const ffm_update_shape &s = u->s;
    const size_t B = s.batch, O = s.obs_dim, IC = s.obs_dim + s.act_dim, H1 = s.hidden1, H2 = s.hidden2;
    const size_t A = s.act_dim;
    Scratch<L> t;
    L *p = reinterpret_cast<L *>(u->low_scratch.data());
    auto take = [&p](size_t n) { L *q = p; p += n; return q; };
    t.x_actor = take(B * O), t.xn_actor = take(B * O);
    t.x_critic = take(B * IC), t.xn_critic = take(B * IC), t.x_actor_critic = take(B * IC);
    t.tz1 = take(B * H1), t.th1 = take(B * H1), t.h1 = take(B * H1), t.d1 = take(B * H1);
    t.z1 = take(B * H1), t.g1 = take(B * H1), t.e1 = take(B * H1), t.dz1 = take(B * H1);
    t.tz2 = take(B * H2), t.th2 = take(B * H2), t.h2 = take(B * H2), t.d2 = take(B * H2);
    t.z2 = take(B * H2), t.g2 = take(B * H2), t.e2 = take(B * H2), t.dz2 = take(B * H2);
    float *f = u->f32_scratch.data();
    auto takef = [&f](size_t n) { float *q = f; f += n; return q; };
    t.tmp_h1 = takef(B * H1), t.tmp_in = takef(B * IC), t.row = takef(H2);
    t.a_next = takef(B * A), t.u3 = takef(B * A), t.a = takef(B * A), t.du3 = takef(B * A);
    t.y = takef(B), t.dq = takef(B);
    t.grad_actor = takef(s.actor_row), t.grad_critic = takef(s.critic_row);
    return t;
}

// The elementwise pieces, one row at a time over restrict-qualified pointers: so each inner loop vectorizes
// (the bf16 conversions included).

// out[j] = (x[j] - mean[j]) / std[j], in the GEMM dtype
template <class L>
void normalize_row(L *__restrict out, const float *__restrict x, const float *__restrict mean,
                   const float *__restrict std_, int n) {
    for (int j = 0; j < n; j++) out[j] = from_f<L>((x[j] - mean[j]) / std_[j]);
}

// (x - mean) / std into columns [0, obs) of a row of width `width`
template <class L> void normalize(L *out, int width, const float *x, const float *mean, const float *std_, int B, int O) {
    for (int b = 0; b < B; b++) normalize_row(out + static_cast<size_t>(b) * width, x + static_cast<size_t>(b) * O, mean, std_, O);
}

// out[j] += c x[j]
template <class X> void axpy(float *__restrict out, float c, const X *__restrict x, int n) {
    for (int j = 0; j < n; j++) out[j] += c * to_f(x[j]);
}

// out[j] = c w[j] where mask[j] > 0, else 0 (a ReLU's backward of an outer product), in the GEMM dtype
template <class L, class W>
void masked_scale_row(L *__restrict out, const L *__restrict mask, float c, const W *__restrict w, int n) {
    for (int j = 0; j < n; j++) out[j] = from_f<L>(to_f(mask[j]) > 0.f ? c * to_f(w[j]) : 0.f);
}

template <class L> void put_action(L *out, int width, int O, const float *a, int B, int A) {
    for (int b = 0; b < B; b++)
        for (int j = 0; j < A; j++) out[b * width + O + j] = from_f<L>(a[b * A + j]);
}

// tanh(z W^T + b) of the actor's few-output layer, on its fp32 master (stacked._small_out); pre: the value before
// tanh (may be NULL). NA outputs at once: each 16-wide chunk of z is converted once and feeds NA independent
// accumulator chains (one dot product at a time is bound by the FMA latency of its one chain: 4x slower here).
template <int NA, class L>
void small_out_fixed(float *out, float *pre, const L *z, const float *W, const float *bias, int B, int H) {
    for (int b = 0; b < B; b++) {
        const L *zb = z + static_cast<size_t>(b) * H;
        float acc[NA][16] = {};
        int j = 0;
        for (; j + 16 <= H; j += 16) {
            float zc[16];
            for (int k = 0; k < 16; k++) zc[k] = to_f(zb[j + k]);
            for (int i = 0; i < NA; i++)
                for (int k = 0; k < 16; k++) acc[i][k] += zc[k] * W[static_cast<size_t>(i) * H + j + k];
        }
        for (int i = 0; i < NA; i++) {
            float v = 0.f;
            for (int k = 0; k < 16; k++) v += acc[i][k];
            for (int jj = j; jj < H; jj++) v += to_f(zb[jj]) * W[static_cast<size_t>(i) * H + jj];
            v += bias[i];
            if (pre) pre[b * NA + i] = v;
            out[b * NA + i] = std::tanh(v);
        }
    }
}

template <class L> void small_out(float *out, float *pre, const L *z, const float *W, const float *bias, int B, int H,
                                  int A) {
    if (A == 6) return small_out_fixed<6>(out, pre, z, W, bias, B, H);    // the arm's 6 joints
    for (int b = 0; b < B; b++)
        for (int i = 0; i < A; i++) {
            float v = dot(z + static_cast<size_t>(b) * H, W + static_cast<size_t>(i) * H, H) + bias[i];
            if (pre) pre[b * A + i] = v;
            out[b * A + i] = std::tanh(v);
        }
}

// Adam on a flat row (stacked._adam), the target's soft update and (kLow) the refresh of the bf16 copies of both,
// in one pass. No branch inside: the loop vectorizes (sqrt and division are exact IEEE operations in vector form).
template <class L, bool kLow>
void adam_lerp(float *__restrict p, float *__restrict m, float *__restrict v, const float *__restrict g, int n,
               float step_size, float bc2_sqrt, float *__restrict target, float tau, L *__restrict p_low,
               L *__restrict target_low) {
    for (int i = 0; i < n; i++) {
        const float gi = g[i];
        const float mi = m[i] + kOneMinusBeta1 * (gi - m[i]);
        const float vi = v[i] * kBeta2 + kOneMinusBeta2 * gi * gi;
        const float denom = std::sqrt(vi) / bc2_sqrt + kEps;
        const float pi = p[i] - step_size * mi / denom;
        const float ti = target[i] + tau * (pi - target[i]);
        m[i] = mi, v[i] = vi, p[i] = pi, target[i] = ti;
        if constexpr (kLow) {
            p_low[i] = from_f<L>(pi);
            target_low[i] = from_f<L>(ti);
        }
    }
}

// out[b, j] = in[b, j] if mask[b, j] > 0 else 0, in the GEMM dtype (a ReLU's backward)
template <class L> void relu_back(L *__restrict out, const float *__restrict in, const L *__restrict mask, size_t n) {
    for (size_t i = 0; i < n; i++) out[i] = from_f<L>(to_f(mask[i]) > 0.f ? in[i] : 0.f);
}

// column sums over the batch of a (B x n) matrix in the GEMM dtype, fp32 (a bias gradient)
template <class L> void column_sum(float *out, const L *d, int B, int n) {
    for (int j = 0; j < n; j++) out[j] = 0.f;
    for (int b = 0; b < B; b++) axpy(out, 1.f, d + static_cast<size_t>(b) * n, n);
}

// The backward through a network's two hidden layers, given d2 (B x h2, the gradient at layer 2's output, its
// ReLU already applied): d1 = (h1 > 0) (d2 W2) into d1 (tmp: B x h1 fp32 scratch), and the weight and bias
// gradients of layers 1 and 2 into grad at the layout's offsets off[0..3]. x: the network's input (B x in).
template <class L>
void backward_hidden(ffm_update *u, Gemm &wgrad1, float *grad, const int32_t *off, L *d1, float *tmp, const L *d2,
                     const L *h1, const L *x, const L *W2) {
    const int B = u->s.batch, H1 = u->s.hidden1, H2 = u->s.hidden2;
    u->back2.run(u->strm, d2, W2, tmp);
    relu_back(d1, tmp, h1, static_cast<size_t>(B) * H1);
    wgrad1.run(u->strm, d1, x, grad + off[0]);
    column_sum(grad + off[1], d1, B, H1);
    u->wgrad2.run(u->strm, d2, h1, grad + off[2]);
    column_sum(grad + off[3], d2, B, H2);
}

template <class L> int step_impl(ffm_update *u, ffm_update_io *io) {
    const ffm_update_shape &s = u->s;
    const int B = s.batch, O = s.obs_dim, A = s.act_dim, IC = s.obs_dim + s.act_dim, H1 = s.hidden1, H2 = s.hidden2;
    const int *oa = s.actor_offsets, *oc = s.critic_offsets;
    constexpr bool bf16 = std::is_same<L, uint16_t>::value;
    Scratch<L> t = carve<L>(u);
    dnnl::stream &st = u->strm;
    // the GEMMs' weights: the bf16 copies, or the fp32 masters themselves
    L *Pa = bf16 ? reinterpret_cast<L *>(io->actor_low) : reinterpret_cast<L *>(io->actor);
    L *Pc = bf16 ? reinterpret_cast<L *>(io->critic_low) : reinterpret_cast<L *>(io->critic);
    L *Pat = bf16 ? reinterpret_cast<L *>(io->actor_target_low) : reinterpret_cast<L *>(io->actor_target);
    L *Pct = bf16 ? reinterpret_cast<L *>(io->critic_target_low) : reinterpret_cast<L *>(io->critic_target);
    const float *Pa32 = io->actor, *Pat32 = io->actor_target;   // the actor's output layer: fp32 masters
    const size_t bh1 = static_cast<size_t>(B) * H1;

    // --- critic: one TD step towards y = r + gamma (1 - done) Q'(s', mu'(s'))
    normalize(t.xn_actor, O, io->next_obs, io->mean_a, io->std_a, B, O);
    u->fwd1_actor.run(st, t.xn_actor, Pat + oa[0], t.tz1, Pat + oa[1]);
    u->fwd2.run(st, t.tz1, Pat + oa[2], t.tz2, Pat + oa[3]);
    small_out(t.a_next, static_cast<float *>(nullptr), t.tz2, Pat32 + oa[4], Pat32 + oa[5], B, H2, A);
    normalize(t.xn_critic, IC, io->next_obs, io->mean_c, io->std_c, B, O);
    put_action(t.xn_critic, IC, O, t.a_next, B, A);
    u->fwd1_critic.run(st, t.xn_critic, Pct + oc[0], t.th1, Pct + oc[1]);
    u->fwd2.run(st, t.th1, Pct + oc[2], t.th2, Pct + oc[3]);
    const float target_b = to_f(Pct[oc[5]]);
    for (int b = 0; b < B; b++)
        t.y[b] = io->rew[b] + s.gamma * (1.f - io->done[b]) * (dot(t.th2 + static_cast<size_t>(b) * H2, Pct + oc[4], H2) + target_b);
    normalize(t.x_critic, IC, io->obs, io->mean_c, io->std_c, B, O);
    for (int b = 0; b < B; b++)
        for (int j = 0; j < A; j++) t.x_critic[b * IC + O + j] = from_f<L>(io->act[b * A + j]);
    u->fwd1_critic.run(st, t.x_critic, Pc + oc[0], t.h1, Pc + oc[1]);
    u->fwd2.run(st, t.h1, Pc + oc[2], t.h2, Pc + oc[3]);
    const float q_b = to_f(Pc[oc[5]]);
    float loss = 0.f;
    for (int b = 0; b < B; b++) {
        const float diff = dot(t.h2 + static_cast<size_t>(b) * H2, Pc + oc[4], H2) + q_b - t.y[b];
        loss += diff * diff;
        t.dq[b] = diff * (2.0f / static_cast<float>(B));
    }
    io->critic_loss = loss / static_cast<float>(B);
    for (int b = 0; b < B; b++) {
        const size_t r = static_cast<size_t>(b) * H2;
        masked_scale_row(t.d2 + r, t.h2 + r, t.dq[b], Pc + oc[4], H2);
    }
    float *gc = t.grad_critic;
    backward_hidden(u, u->wgrad1_critic, gc, oc, t.d1, t.tmp_h1, t.d2, t.h1, t.x_critic, Pc + oc[2]);
    for (int j = 0; j < H2; j++) gc[oc[4] + j] = 0.f;
    float db = 0.f;
    for (int b = 0; b < B; b++) {
        axpy(gc + oc[4], t.dq[b], t.h2 + static_cast<size_t>(b) * H2, H2);
        db += t.dq[b];
    }
    gc[oc[5]] = db;
    // Adam on the critic; the critic's target follows in the same pass (in warm-up as after the actor step: the
    // soft update reads only the new critic), and the bf16 copies of both
    adam_lerp<L, bf16>(io->critic, io->critic_m, io->critic_v, gc, s.critic_row, io->critic_step_size,
                       io->critic_bc2_sqrt, io->critic_target, s.tau, Pc, Pct);
    if (!io->actor_step) {
        io->actor_loss = NAN;
        return 0;
    }
    // --- actor: ascend Q(s, mu(s)) on the critic just updated (Table 3's order)
    normalize(t.x_actor, O, io->obs, io->mean_a, io->std_a, B, O);
    u->fwd1_actor.run(st, t.x_actor, Pa + oa[0], t.z1, Pa + oa[1]);
    u->fwd2.run(st, t.z1, Pa + oa[2], t.z2, Pa + oa[3]);
    small_out(t.a, t.u3, t.z2, Pa32 + oa[4], Pa32 + oa[5], B, H2, A);
    normalize(t.x_actor_critic, IC, io->obs, io->mean_c, io->std_c, B, O);
    put_action(t.x_actor_critic, IC, O, t.a, B, A);
    u->fwd1_critic.run(st, t.x_actor_critic, Pc + oc[0], t.g1, Pc + oc[1]);
    u->fwd2.run(st, t.g1, Pc + oc[2], t.g2, Pc + oc[3]);
    const float qn_b = to_f(Pc[oc[5]]);
    float qsum = 0.f;
    for (int b = 0; b < B; b++) qsum += dot(t.g2 + static_cast<size_t>(b) * H2, Pc + oc[4], H2) + qn_b;
    float actor_loss = -qsum / static_cast<float>(B);
    if (s.pre_tanh_l2 > 0.f) {
        float u2 = 0.f;
        for (int i = 0; i < B * A; i++) u2 += t.u3[i] * t.u3[i];
        actor_loss += s.pre_tanh_l2 * (u2 / static_cast<float>(B * A));
    }
    io->actor_loss = actor_loss;
    const float inv_b = -1.0f / static_cast<float>(B);
    for (int b = 0; b < B; b++) {
        const size_t r = static_cast<size_t>(b) * H2;
        masked_scale_row(t.e2 + r, t.g2 + r, inv_b, Pc + oc[4], H2);
    }
    u->back2.run(st, t.e2, Pc + oc[2], t.tmp_h1);
    relu_back(t.e1, t.tmp_h1, t.g1, bh1);
    u->back1_critic.run(st, t.e1, Pc + oc[0], t.tmp_in);      // (B x (obs + act)): the action columns kept
    const float l2_scale = 2.0f * s.pre_tanh_l2 / static_cast<float>(B * A);
    for (int b = 0; b < B; b++)
        for (int j = 0; j < A; j++) {
            const float aj = t.a[b * A + j];
            float d = t.tmp_in[static_cast<size_t>(b) * IC + O + j] * (1.f - aj * aj);
            if (s.pre_tanh_l2 > 0.f) d += l2_scale * t.u3[b * A + j];
            t.du3[b * A + j] = d;
        }
    const float *W3 = Pa32 + oa[4];
    for (int b = 0; b < B; b++) {      // dz2 = (z2 > 0) (du3 W3), a row at a time through t.row
        for (int j = 0; j < H2; j++) t.row[j] = 0.f;
        for (int k = 0; k < A; k++) axpy(t.row, t.du3[b * A + k], W3 + static_cast<size_t>(k) * H2, H2);
        const size_t r = static_cast<size_t>(b) * H2;
        relu_back(t.dz2 + r, t.row, t.z2 + r, static_cast<size_t>(H2));
    }
    float *ga = t.grad_actor;
    backward_hidden(u, u->wgrad1_actor, ga, oa, t.dz1, t.tmp_h1, t.dz2, t.z1, t.x_actor, Pa + oa[2]);
    for (int k = 0; k < A; k++) {
        float *row = ga + oa[4] + static_cast<size_t>(k) * H2;
        for (int j = 0; j < H2; j++) row[j] = 0.f;
        float sb = 0.f;
        for (int b = 0; b < B; b++) {
            axpy(row, t.du3[b * A + k], t.z2 + static_cast<size_t>(b) * H2, H2);
            sb += t.du3[b * A + k];
        }
        ga[oa[5] + k] = sb;
    }
    adam_lerp<L, bf16>(io->actor, io->actor_m, io->actor_v, ga, s.actor_row, io->actor_step_size,
                       io->actor_bc2_sqrt, io->actor_target, s.tau, Pa, Pat);
    return 0;
}

bool check_shape(const ffm_update_shape *s, std::string &why) {
    if (!s) return why = "shape is NULL", false;
    if (s->abi_version != FFM_UPDATE_ABI_VERSION)
        return why = "abi_version " + std::to_string(s->abi_version) + ", this library is " +
                     std::to_string(FFM_UPDATE_ABI_VERSION), false;
    auto in = [](int v, int lo, int hi) { return v >= lo && v <= hi; };
    if (!in(s->obs_dim, 1, 4096) || !in(s->act_dim, 1, 4096)) return why = "obs_dim or act_dim out of 1..4096", false;
    if (!in(s->hidden1, 1, 8192) || !in(s->hidden2, 1, 8192)) return why = "hidden sizes out of 1..8192", false;
    if (!in(s->batch, 1, 65536)) return why = "batch out of 1..65536", false;
    if (s->bf16 != 0 && s->bf16 != 1) return why = "bf16 must be 0 or 1", false;
    if (!(s->gamma >= 0.f && s->gamma <= 1.f) || !(s->tau >= 0.f && s->tau <= 1.f) || !(s->pre_tanh_l2 >= 0.f) ||
        !std::isfinite(s->pre_tanh_l2))
        return why = "gamma and tau must be in [0, 1], pre_tanh_l2 finite and >= 0", false;
    const long ic = static_cast<long>(s->obs_dim) + s->act_dim;
    const long na[6] = {static_cast<long>(s->hidden1) * s->obs_dim, s->hidden1, static_cast<long>(s->hidden2) * s->hidden1,
                        s->hidden2, static_cast<long>(s->act_dim) * s->hidden2, s->act_dim};
    const long nc[6] = {static_cast<long>(s->hidden1) * ic, s->hidden1, static_cast<long>(s->hidden2) * s->hidden1,
                        s->hidden2, s->hidden2, 1};
    auto fits = [](const int32_t *off, const long *n, int row) {
        long end = 0;
        for (int i = 0; i < 6; i++) {
            if (off[i] < end) return false;     // in order, not overlapping
            end = static_cast<long>(off[i]) + n[i];
        }
        return end <= row;
    };
    if (!fits(s->actor_offsets, na, s->actor_row)) return why = "actor offsets overlap or exceed actor_row", false;
    if (!fits(s->critic_offsets, nc, s->critic_row)) return why = "critic offsets overlap or exceed critic_row", false;
    return true;
}

void set_err(char *err, size_t len, const std::string &msg) {
    if (err && len) {
        std::strncpy(err, msg.c_str(), len - 1);
        err[len - 1] = '\0';
    }
}

}  // namespace

extern "C" {

int ffm_update_abi_version(void) { return FFM_UPDATE_ABI_VERSION; }
size_t ffm_update_shape_size(void) { return sizeof(ffm_update_shape); }
size_t ffm_update_io_size(void) { return sizeof(ffm_update_io); }

long ffm_update_shape_offset(int field) {
#define O(f) offsetof(ffm_update_shape, f)
    static const size_t off[] = {O(abi_version), O(obs_dim), O(act_dim), O(hidden1), O(hidden2), O(batch), O(bf16),
                                 O(actor_offsets), O(actor_row), O(critic_offsets), O(critic_row), O(gamma), O(tau),
                                 O(pre_tanh_l2)};
#undef O
    return field >= 0 && field < static_cast<int>(sizeof off / sizeof off[0]) ? static_cast<long>(off[field]) : -1;
}

long ffm_update_io_offset(int field) {
#define O(f) offsetof(ffm_update_io, f)
    static const size_t off[] = {O(obs), O(act), O(rew), O(next_obs), O(done), O(mean_a), O(std_a), O(mean_c),
                                 O(std_c), O(actor_step_size), O(actor_bc2_sqrt), O(critic_step_size),
                                 O(critic_bc2_sqrt), O(actor), O(critic), O(actor_target), O(critic_target),
                                 O(actor_m), O(actor_v), O(critic_m), O(critic_v), O(actor_low), O(critic_low),
                                 O(actor_target_low), O(critic_target_low), O(actor_step), O(critic_loss),
                                 O(actor_loss)};
#undef O
    return field >= 0 && field < static_cast<int>(sizeof off / sizeof off[0]) ? static_cast<long>(off[field]) : -1;
}

ffm_update *ffm_update_create(const ffm_update_shape *shape, char *err, size_t err_len) {
    std::string why;
    if (!check_shape(shape, why)) {
        set_err(err, err_len, "ffm_update_create: " + why);
        return nullptr;
    }
    ffm_update *u = new (std::nothrow) ffm_update();
    if (!u) {
        set_err(err, err_len, "ffm_update_create: out of memory");
        return nullptr;
    }
    try {
        omp_set_num_threads(1);
        u->s = *shape;
        const ffm_update_shape &s = u->s;
        u->eng = dnnl::engine(dnnl::engine::kind::cpu, 0);
        u->strm = dnnl::stream(u->eng);
        const Dt in = s.bf16 ? Dt::bf16 : Dt::f32;
        const int B = s.batch, O = s.obs_dim, IC = s.obs_dim + s.act_dim, H1 = s.hidden1, H2 = s.hidden2;
        u->fwd1_actor = make_gemm(u->eng, B, O, H1, false, true, in, in, true);
        u->fwd1_critic = make_gemm(u->eng, B, IC, H1, false, true, in, in, true);
        u->fwd2 = make_gemm(u->eng, B, H1, H2, false, true, in, in, true);
        u->back2 = make_gemm(u->eng, B, H2, H1, false, false, in, Dt::f32, false);
        u->back1_critic = make_gemm(u->eng, B, H1, IC, false, false, in, Dt::f32, false);
        u->wgrad1_actor = make_gemm(u->eng, H1, B, O, true, false, in, Dt::f32, false);
        u->wgrad1_critic = make_gemm(u->eng, H1, B, IC, true, false, in, Dt::f32, false);
        u->wgrad2 = make_gemm(u->eng, H2, B, H1, true, false, in, Dt::f32, false);
        u->low_scratch.assign(low_count(s) * (s.bf16 ? 2 : 4), 0);
        u->f32_scratch.assign(f32_count(s), 0.f);
    } catch (const std::exception &e) {
        // oneDNN has bf16 matmul primitives only where the CPU has bf16 arithmetic (AVX-512 BF16 or AMX): on an
        // AVX2 CPU the bf16 shape cannot be created at all, so say what to change
        const bool bf16 = shape->bf16 == 1;
        set_err(err, err_len, std::string("ffm_update_create: oneDNN: ") + e.what() +
                                  (bf16 ? " (bf16 GEMMs need AVX-512 BF16 or AMX, which this CPU may lack: "
                                          "set agent.gemm_dtype = \"fp32\")" : ""));
        delete u;
        return nullptr;
    }
    return u;
}

void ffm_update_destroy(ffm_update *u) { delete u; }

const char *ffm_update_error(const ffm_update *u) { return u ? u->err.c_str() : "ffm_update is NULL"; }

const char *ffm_update_gemm_impl(const ffm_update *u) { return u ? u->fwd2.impl.c_str() : ""; }

int ffm_update_step(ffm_update *u, ffm_update_io *io) {
    if (!u || !io) return -1;
    const void *need[] = {io->obs, io->act, io->rew, io->next_obs, io->done, io->mean_a, io->std_a, io->mean_c,
                          io->std_c, io->actor, io->critic, io->actor_target, io->critic_target, io->actor_m,
                          io->actor_v, io->critic_m, io->critic_v};
    for (const void *p : need)
        if (!p) return u->err = "ffm_update_step: a buffer is NULL", -1;
    if (u->s.bf16 && (!io->actor_low || !io->critic_low || !io->actor_target_low || !io->critic_target_low))
        return u->err = "ffm_update_step: bf16 mode needs the four bf16 rows", -1;
    // Denormals flushed to zero (FTZ) and read as zero (DAZ) inside the step, the caller's MXCSR restored after.
    // Why: Adam's v of a weight whose gradient stopped (a dead ReLU unit) decays by 0.999 per step and spends
    // ~16,000 steps in the denormal range (1e-38 to 1e-45), where every operation on it takes a microcode
    // assist; in a training run that made the whole update 1.7x slower (docs/training.md, session 9). What it
    // changes: values below 1.2e-38 become 0; such a weight's Adam step is ~1e-30 lr either way.
    const unsigned int mxcsr = _mm_getcsr();
    _mm_setcsr(mxcsr | 0x8040u);   // FTZ (bit 15) | DAZ (bit 6)
    int rc = -1;
    try {
        omp_set_num_threads(1);   // per calling thread: the team size is a per-thread setting
        rc = u->s.bf16 ? step_impl<uint16_t>(u, io) : step_impl<float>(u, io);
    } catch (const std::exception &e) {
        u->err = std::string("ffm_update_step: oneDNN: ") + e.what();
    }
    _mm_setcsr(mxcsr);
    return rc;
}

int ffm_update_steps(ffm_update *u, ffm_update_io *io, int n) {
    if (!u || !io || n < 0) return -1;
    for (int i = 0; i < n; i++) {
        const int rc = ffm_update_step(u, &io[i]);
        if (rc != 0) return rc;
    }
    return 0;
}

}  // extern "C"
