/* cmocka: the C runtime (policy compiled from the exported parity header) against PyTorch. */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>

#include "parity_common.h"

static const char *cases_path, *actions_out_path;

static void test_parity_with_pytorch(void **unused)
{
    parity_data d;
    parity_result r;
    float *acts;
    (void)unused;
    assert_int_equal(parity_load(&d, cases_path), 0);
    assert_true(d.n_state + d.n_obs >= 10000);
    acts = malloc((size_t)(d.n_state + d.n_obs) * 6 * sizeof(float));
    assert_non_null(acts);
    parity_run(&r, &d, ffm_policy_compiled(), acts, NULL);
    print_message("parity: %ld vectors (%d states through the builder, %d observations), max |da| %.3g, "
                  "max |dtorque| %.3g Nm, tolerance %.0e\n", r.n, d.n_state, d.n_obs, r.max_err,
                  r.max_err_torque, FFM_PARITY_TOL);
    assert_int_equal(r.n_fault, 0);
    assert_int_equal(r.n_fail, 0);
    assert_true(r.max_err <= FFM_PARITY_TOL);
    if (actions_out_path) { /* the x86 actions, for the ARM build to match */
        FILE *f = fopen(actions_out_path, "wb");
        assert_non_null(f);
        assert_int_equal(fwrite(acts, sizeof(float), (size_t)r.n * 6, f), (size_t)r.n * 6);
        fclose(f);
    }
    free(acts);
    parity_free(&d);
}

int main(int argc, char **argv)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_parity_with_pytorch)};
    if (argc < 2) { fprintf(stderr, "usage: %s PARITY_CASES.bin [ACTIONS_OUT.bin]\n", argv[0]); return 2; }
    cases_path = argv[1];
    actions_out_path = argc > 2 ? argv[2] : NULL;
    return cmocka_run_group_tests_name("runtime parity", tests, NULL, NULL);
}
