/* check-bits runner: the fp32 core with the compiled-in policy over N recorded states, one hash of every
 * torque bit and fault word. Built by tests/runtime/check_bits.sh with each compiler / level / target of
 * the matrix; every build must print the same hash (runtime/README.md, "Bit-exact builds").
 *   bits_main STATES.f64 [N] [ACTIONS_OUT.f32]   STATES.f64: n x 41 little-endian doubles (ffm_state order) */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ffm_policy.h"

static uint64_t fnv1a64(uint64_t h, uint32_t word)
{
    int k;
    for (k = 0; k < 4; k++) { /* little-endian bytes whatever the host */
        h ^= (uint64_t)((word >> (8 * k)) & 0xFFu);
        h *= 1099511628211ull;
    }
    return h;
}

int main(int argc, char **argv)
{
    static ffm_runtime rt;
    FILE *f, *out = NULL;
    long n_max = argc > 2 ? atol(argv[2]) : 10000, n = 0, n_fault = 0;
    uint64_t h = 14695981039346656037ull;
    ffm_state s;
    if (argc < 2) { fprintf(stderr, "usage: %s STATES.f64 [N] [ACTIONS_OUT.f32]\n", argv[0]); return 2; }
    if (ffm_runtime_init(&rt, ffm_policy_compiled()) != 0) { fprintf(stderr, "bits: policy check failed\n"); return 2; }
    f = fopen(argv[1], "rb");
    if (f == NULL) { fprintf(stderr, "bits: cannot open %s\n", argv[1]); return 2; }
    if (argc > 3 && (out = fopen(argv[3], "wb")) == NULL) { fprintf(stderr, "bits: cannot write %s\n", argv[3]); return 2; }
    while (n < n_max && fread(&s, sizeof s, 1, f) == 1) {
        float t[FFM_ACT_DIM];
        uint32_t faults = ffm_act(t, &rt, &s), u;
        int j;
        for (j = 0; j < FFM_ACT_DIM; j++) {
            memcpy(&u, &t[j], sizeof u);
            h = fnv1a64(h, u);
        }
        h = fnv1a64(h, faults);
        n_fault += faults != 0;
        if (out != NULL && fwrite(t, sizeof t, 1, out) != 1) { fprintf(stderr, "bits: write failed\n"); return 2; }
        n++;
    }
    fclose(f);
    if (out != NULL && fclose(out) != 0) { fprintf(stderr, "bits: write failed\n"); return 2; }
    if (n < n_max) { fprintf(stderr, "bits: %s holds %ld states, %ld asked\n", argv[1], n, n_max); return 2; }
    printf("%016llx n=%ld faults=%ld\n", (unsigned long long)h, n, n_fault);
    return 0;
}
