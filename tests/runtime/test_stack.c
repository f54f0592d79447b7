/* Stack painting: runs ffm_runtime_init and ffm_act (valid, faulty and NULL inputs: every path) on a thread
 * whose stack is a painted buffer, then finds the deepest byte written. The datasheet's stack figure
 * (runtime/README.md, "Memory") is checked against it: the measured peak must stay within FFM_STACK_BOUND.
 *   test_stack BOUND_BYTES */
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ffm_policy.h"

#define STACK_BYTES (256u * 1024u)
#define PAINT 0xA5u

static ffm_runtime rt; /* caller-owned, not on the measured stack: as the datasheet says to place it */
static uint32_t result;

static void *run(void *arg)
{
    ffm_state s;
    float t[FFM_ACT_DIM];
    (void)arg;
    result = ffm_runtime_init(&rt, ffm_policy_compiled());
    memset(&s, 0, sizeof s);
    s.ee_quat[0] = 1.0; s.target_quat[0] = 0.7071; s.target_quat[2] = 0.7071;
    s.ee_pos[2] = 2.675; s.target_pos[0] = 0.8; s.target_pos[2] = 1.6; s.obstacle_pos[0] = 1.5;
    result |= ffm_act(t, &rt, &s);                 /* the nominal tick */
    s.joint_vel[0] = 1e9;
    (void)ffm_act(t, &rt, &s);                     /* range fault */
    s.ee_quat[0] = 0.0;
    (void)ffm_act(t, &rt, &s);                     /* zero quaternion */
    (void)ffm_act(t, &rt, NULL);                   /* NULL state */
    {
        float obs[FFM_OBS_DIM];
        (void)ffm_obs_build(obs, &s);
        (void)ffm_act_obs(t, &rt, obs);
    }
    return NULL;
}

static void *idle(void *arg) { return arg; }

/* Peak bytes of a painted thread stack that fn touched (glibc keeps the thread's TLS and descriptor in it). */
static long painted_peak(unsigned char *stack, void *(*fn)(void *))
{
    pthread_attr_t attr;
    pthread_t th;
    size_t i;
    memset(stack, PAINT, STACK_BYTES);
    if (pthread_attr_init(&attr) != 0 || pthread_attr_setstack(&attr, stack, STACK_BYTES) != 0 ||
        pthread_create(&th, &attr, fn, NULL) != 0 || pthread_join(th, NULL) != 0) return -1;
    for (i = 0; i < STACK_BYTES && stack[i] == PAINT; i++) {} /* the stack grows down: first touched byte */
    return (long)(STACK_BYTES - i);
}

int main(int argc, char **argv)
{
    long bound = argc > 1 ? atol(argv[1]) : 4096;
    unsigned char *stack = aligned_alloc(4096, STACK_BYTES);
    long base, peak, used;
    if (stack == NULL) return 2;
    base = painted_peak(stack, idle);  /* thread start-up alone */
    peak = painted_peak(stack, run);   /* + ffm_runtime_init and ffm_act on every path */
    if (base < 0 || peak < 0) { fprintf(stderr, "stack: cannot run the painted thread\n"); return 2; }
    used = peak - base;
    printf("stack: the core used %ld bytes (painted peak %ld, thread start-up alone %ld), bound %ld, policy faults 0x%x\n",
           used, peak, base, bound, (unsigned)result);
    free(stack);
    if (result != 0) { fprintf(stderr, "stack: the nominal tick faulted\n"); return 1; }
#if defined(__SANITIZE_ADDRESS__)
    printf("stack: ASan build: frames are redzoned, bound not asserted\n");
    return 0;
#else
    return used <= bound ? 0 : 1;
#endif
}
