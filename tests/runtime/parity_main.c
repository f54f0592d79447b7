/* Plain parity runner (no cmocka: it is cross-compiled for 32-bit ARM Linux and run under qemu-arm).
 * Compares against PyTorch and, when given, against the x86 build's actions; prints the closing line. */
#include <stdio.h>
#include <stdlib.h>

#include "parity_common.h"

int main(int argc, char **argv)
{
    parity_data d;
    parity_result r;
    float *ref = NULL;
    if (argc < 2) { fprintf(stderr, "usage: %s PARITY_CASES.bin [X86_ACTIONS.bin]\n", argv[0]); return 2; }
    if (parity_load(&d, argv[1]) != 0) return 2;
    if (argc > 2) {
        FILE *f = fopen(argv[2], "rb");
        size_t n = (size_t)(d.n_state + d.n_obs) * 6;
        ref = malloc(n * sizeof(float));
        if (f == NULL || ref == NULL || fread(ref, sizeof(float), n, f) != n) {
            fprintf(stderr, "parity: cannot read %s\n", argv[2]);
            return 2;
        }
        fclose(f);
    }
    parity_run(&r, &d, ffm_policy_compiled(), NULL, ref);
    printf("parity (%s, %d-bit): %ld vectors, max |da| vs torch %.3g, max |dtorque| %.3g Nm, max |da| vs x86 %s%.3g,"
           " tolerance %.0e\n", argv[0], (int)(sizeof(void *) * 8), r.n, r.max_err, r.max_err_torque,
           ref ? "" : "(not given) ", r.max_err_vs_ref, FFM_PARITY_TOL);
    printf("%ld passed, %ld failed\n", r.n - (r.n_fail > 0 ? r.n_fail : 0), r.n_fail < 0 ? 1 : r.n_fail);
    free(ref);
    parity_free(&d);
    return r.n_fail == 0 && r.n >= 10000 ? 0 : 1;
}
