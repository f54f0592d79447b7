/* What the runtime benches share (bench code, not the core): the clock, the sort order of the samples, and
 * the reader of a recorded state file given as `PROG STATES.f64 N`. */
#ifndef FFM_BENCH_COMMON_H
#define FFM_BENCH_COMMON_H

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "ffm_policy.h"

static inline double bench_now_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec * 1e9 + (double)t.tv_nsec;
}

static inline int bench_cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* argv = PROG STATES.f64 N (N x 41 little-endian doubles, ffm_state order): the first N states into
 * states[0..n_cap). Returns N, or -1 after one line on stderr naming what is wrong (the caller exits 2). */
static inline long bench_read_states(ffm_state *states, long n_cap, int argc, char **argv, const char *name)
{
    long n_max = -1, n = 0;
    char *end;
    FILE *f;
    if (argc != 3) { fprintf(stderr, "usage: %s STATES.f64 N\n", argv[0]); return -1; }
    n_max = strtol(argv[2], &end, 10);
    if (end == argv[2] || *end != '\0' || n_max < 1 || n_max > n_cap) {
        fprintf(stderr, "%s: N must be 1..%ld\n", name, n_cap); return -1; }
    f = fopen(argv[1], "rb");
    if (f == NULL) { fprintf(stderr, "%s: cannot open %s\n", name, argv[1]); return -1; }
    while (n < n_max && fread(&states[n], sizeof states[0], 1, f) == 1) n++;
    fclose(f);
    if (n < n_max) { fprintf(stderr, "%s: %s holds %ld states, %ld asked\n", name, argv[1], n, n_max); return -1; }
    return n;
}

#endif
