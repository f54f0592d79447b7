/* cmocka tests of ffm_lcm_url_check (lcmtypes/ffm_lcm_url.h): the ttl=0 guard parses the URL (issue 13),
 * where it used to look for the substring "ttl=0". */
#include <setjmp.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#include <cmocka.h>

#include "ffm_lcm_url.h"

static int ok(const char *url)
{
    char why[128];
    ffm_lcm_url_provider p;
    int r = ffm_lcm_url_check(url, &p, why, sizeof why);
    if (r == 0) assert_string_equal(why, "");
    else assert_true(strlen(why) > 0);   /* every rejection says why */
    return r == 0;
}

/* ok() is false for each of urls[0..n): a URL that passes fails the test, named. */
static void all_refused(const char *const *urls, size_t n)
{
    size_t i;
    for (i = 0; i < n; i++) {
        if (ok(urls[i])) fail_msg("accepted: \"%s\"", urls[i]);
    }
}

static void accepts_exactly_ttl_zero(void **unused)
{
    ffm_lcm_url_provider p = FFM_LCM_URL_FILE;
    (void)unused;
    assert_true(ok("udpm://239.255.76.67:7667?ttl=0"));
    assert_true(ok("udpm://224.0.0.1:1?ttl=0"));
    assert_true(ok("udpm://239.255.255.255:65535?ttl=0"));
    assert_true(ok("udpm://?ttl=0"));                      /* LCM's default group */
    assert_int_equal(ffm_lcm_url_check("udpm://239.255.76.67:7667?ttl=0", &p, NULL, 0), 0);
    assert_int_equal(p, FFM_LCM_URL_UDPM);
}

/* Refused: every ttl but exactly one ttl=0, and a network part the check cannot read. */
static const char *const refused[] = {
    "udpm://239.255.76.67:7667?ttl=05",                   /* the example: sent with TTL 5 */
    "udpm://239.255.76.67:7667?ttl=0x",
    "udpm://239.255.76.67:7667?ttl=00",
    "udpm://239.255.76.67:7667?ttl=+0",
    "udpm://239.255.76.67:7667?ttl=-0",
    "udpm://239.255.76.67:7667?ttl= 0",
    "udpm://239.255.76.67:7667?ttl=",
    "udpm://239.255.76.67:7667?ttl=1",
    "udpm://239.255.76.67:7667?attl=0",
    "udpm://239.255.76.67:7667?TTL=0",
    "udpm://239.255.76.67:7667?ttl",
    "udpm://239.255.76.67:7667?",
    "udpm://239.255.76.67:7667",                          /* missing ttl */
    "udpm://239.255.76.67:7667?ttl=0&ttl=0",              /* twice */
    "udpm://239.255.76.67:7667?ttl=0&ttl=5",
    "udpm://239.255.76.67:7667?ttl=5&ttl=0",
    "udpm://239.255.76.67:7667?recv_buf_size=1&ttl=0",
    "udpm://239.255.76.67:7667?ttl=0&recv_buf_size=1",
    "udpm://239.255.76.67:7667?ttl=0#x",
    "udpm://239.255.76.67:7667?ttl=0?ttl=5",
    "udpm://239.255.76.67:7667?x=ttl=0",
    "udpm://239.255.76.67:7667?ttl=0\n",
    /* the network part */
    "udpm://10.0.0.1:7667?ttl=0",           /* not multicast */
    "udpm://0340.0.0.1:7667?ttl=0",         /* octal to inet_aton */
    "udpm://0xef.0.0.1:7667?ttl=0",
    "udpm://239.255.76:7667?ttl=0",
    "udpm://239.255.76.67.1:7667?ttl=0",
    "udpm://239.255.76.256:7667?ttl=0",
    "udpm://239.255.76.67?ttl=0",
    "udpm://239.255.76.67:?ttl=0",
    "udpm://239.255.76.67:0?ttl=0",
    "udpm://239.255.76.67:65536?ttl=0",
    "udpm://239.255.76.67:07667?ttl=0",
    "udpm://239.255.76.67:7667/x?ttl=0",
    "udpm://host:7667?ttl=0",
    "udpm://239.255.76.67:7667&ttl=0",
};

static void rejects_every_other_ttl_and_a_network_part_it_cannot_read(void **unused)
{
    (void)unused;
    all_refused(refused, sizeof refused / sizeof refused[0]);
}

static void other_providers(void **unused)
{
    ffm_lcm_url_provider p = FFM_LCM_URL_UDPM;
    (void)unused;
    assert_true(ok("memq://"));                              /* in-process: no datagram */
    assert_int_equal(ffm_lcm_url_check("memq://", &p, NULL, 0), 0);
    assert_int_equal(p, FFM_LCM_URL_MEMQ);
    assert_true(ok("file:///tmp/x.lcmlog?mode=w"));          /* a log on disk: no datagram */
    assert_false(ok("file://"));
    assert_false(ok("tcpq://10.0.0.1:7700"));                /* connects, possibly off the host */
    assert_false(ok("udp://239.255.76.67:7667?ttl=0"));
    assert_false(ok("UDPM://239.255.76.67:7667?ttl=0"));
    assert_false(ok("xudpm://239.255.76.67:7667?ttl=0"));
    assert_false(ok("udpm:/239.255.76.67:7667?ttl=0"));
    assert_false(ok(""));                                    /* LCM_DEFAULT_URL from the environment */
    assert_int_equal(ffm_lcm_url_check(NULL, NULL, NULL, 0), -1);
}

static void the_reason_fits_the_callers_buffer(void **unused)
{
    char why[8];
    char big[FFM_LCM_URL_MAX + 16];
    (void)unused;
    memset(why, 'x', sizeof why);
    assert_int_equal(ffm_lcm_url_check("udpm://239.255.76.67:7667?ttl=05", NULL, why, sizeof why), -1);
    assert_int_equal(why[sizeof why - 1], '\0');
    assert_int_equal(ffm_lcm_url_check("udpm://239.255.76.67:7667?ttl=05", NULL, why, 0), -1);
    memset(big, 'a', sizeof big);
    memcpy(big, "memq://", 7);
    big[sizeof big - 1] = '\0';
    assert_false(ok(big));                                   /* too long */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(accepts_exactly_ttl_zero),
        cmocka_unit_test(rejects_every_other_ttl_and_a_network_part_it_cannot_read),
        cmocka_unit_test(other_providers),
        cmocka_unit_test(the_reason_fits_the_callers_buffer),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
