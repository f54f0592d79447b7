/* ffm_lcm_url.h: the one check of an LCM URL before anything opens it (ffm-flight, ffsim-node).
 *
 * LCM must stay on this machine (SPEC section 9): a udpm:// URL is accepted only when it is parsed into
 *   udpm://[A.B.C.D:PORT]?ttl=0
 * with A.B.C.D an IPv4 multicast group (224-239 first octet) in plain decimal (no leading zeros, no octal
 * or hex forms that inet_aton would read differently), PORT decimal 1-65535, and a query of exactly one
 * parameter, named ttl, whose value is exactly "0". So ttl=05, ttl=0x, ttl=00, ttl=+0, attl=0, TTL=0, a
 * missing ttl, a ttl given twice, any other parameter (recv_buf_size=...) or a fragment are rejected. An
 * empty network part (udpm://?ttl=0) is LCM's default group 239.255.76.67:7667 and accepted.
 *
 * Other providers: memq:// (in-process queue) and file:// (an LCM log on disk) are accepted, since they
 * never send a datagram. Every other provider (tcpq:// connects to a server, possibly on another host, and
 * anything unknown) and an empty URL (lcm_create would then read LCM_DEFAULT_URL from the environment) are
 * rejected.
 *
 * Header-only, C99 and C++: static inline functions, no allocation, no globals, no locale. */
#ifndef FFM_LCM_URL_H
#define FFM_LCM_URL_H

#include <stddef.h>
#include <stdio.h>
#include <string.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FFM_LCM_URL_MAX 1024   /* longer URLs are rejected */

typedef enum { FFM_LCM_URL_UDPM = 0, FFM_LCM_URL_MEMQ, FFM_LCM_URL_FILE } ffm_lcm_url_provider;

static inline int ffm_lcm_url_fail_(char *why, size_t why_len, const char *text)
{
    if (why != NULL && why_len > 0) snprintf(why, why_len, "%s", text);
    return -1;
}

/* Parses a decimal number of 1..max_digits digits without a leading zero (except "0" itself) from
 * s[*i..end); returns it, or -1. */
static inline long ffm_lcm_url_decimal_(const char *s, size_t *i, size_t end, int max_digits)
{
    long v = 0;
    int n = 0;
    size_t start = *i;
    while (*i < end && s[*i] >= '0' && s[*i] <= '9') {
        if (++n > max_digits) return -1;
        v = v * 10 + (s[*i] - '0');
        (*i)++;
    }
    if (n == 0 || (n > 1 && s[start] == '0')) return -1;
    return v;
}

/* 0 when url is accepted (and *provider, if not NULL, says which), -1 when rejected with one line of why in
 * why[0..why_len) (NUL-terminated, truncated to fit; why may be NULL). */
static inline int ffm_lcm_url_check(const char *url, ffm_lcm_url_provider *provider, char *why, size_t why_len)
{
    size_t len, i, sep, q, net_end;
    if (why != NULL && why_len > 0) why[0] = '\0';
    if (url == NULL || url[0] == '\0')
        return ffm_lcm_url_fail_(why, why_len, "empty LCM URL (LCM would take LCM_DEFAULT_URL from the environment)");
    /* cppcheck, given a short literal, reads past its NUL here; the loop stops at the NUL */
    /* cppcheck-suppress arrayIndexOutOfBoundsCond */
    for (len = 0; len < FFM_LCM_URL_MAX && url[len] != '\0'; len++) {
        /* cppcheck-suppress arrayIndexOutOfBounds */
        if ((unsigned char)url[len] <= 0x20 || (unsigned char)url[len] >= 0x7f)
            return ffm_lcm_url_fail_(why, why_len, "LCM URL holds a space, a control or a non-ASCII character");
    }
    if (len >= FFM_LCM_URL_MAX) return ffm_lcm_url_fail_(why, why_len, "LCM URL too long");
    {
        const char *p = strstr(url, "://");
        if (p == NULL) return ffm_lcm_url_fail_(why, why_len, "LCM URL has no provider:// prefix");
        sep = (size_t)(p - url);
    }
    if (sep == 4 && !strncmp(url, "memq", 4)) {
        if (provider != NULL) *provider = FFM_LCM_URL_MEMQ;
        return 0;                                   /* in-process: never on the network */
    }
    if (sep == 4 && !strncmp(url, "file", 4)) {
        if (sep + 3 >= len) return ffm_lcm_url_fail_(why, why_len, "file:// LCM URL names no file");
        if (provider != NULL) *provider = FFM_LCM_URL_FILE;
        return 0;                                   /* a log on disk: never on the network */
    }
    if (!(sep == 4 && !strncmp(url, "udpm", 4)))
        return ffm_lcm_url_fail_(why, why_len, "LCM provider must be udpm://, memq:// or file:// (others may leave the host)");
    /* udpm://network?query */
    i = sep + 3;
    for (q = i; q < len && url[q] != '?'; q++) {
        if (url[q] == '#' || url[q] == '&' || url[q] == '=' || url[q] == '/')
            return ffm_lcm_url_fail_(why, why_len, "udpm:// network part must be A.B.C.D:PORT");
    }
    net_end = q;
    if (net_end > i) {
        long port;
        int k;
        for (k = 0; k < 4; k++) {
            long octet = ffm_lcm_url_decimal_(url, &i, net_end, 3);
            if (octet < 0 || octet > 255) return ffm_lcm_url_fail_(why, why_len, "udpm:// address must be a decimal IPv4 A.B.C.D");
            if (k == 0 && (octet < 224 || octet > 239))
                return ffm_lcm_url_fail_(why, why_len, "udpm:// address must be an IPv4 multicast group (224-239.x.x.x)");
            if (k < 3) {
                if (i >= net_end || url[i] != '.') return ffm_lcm_url_fail_(why, why_len, "udpm:// address must be a decimal IPv4 A.B.C.D");
                i++;
            }
        }
        if (i >= net_end || url[i] != ':') return ffm_lcm_url_fail_(why, why_len, "udpm:// address needs :PORT");
        i++;
        port = ffm_lcm_url_decimal_(url, &i, net_end, 5);
        if (port < 1 || port > 65535 || i != net_end) return ffm_lcm_url_fail_(why, why_len, "udpm:// port must be decimal 1-65535");
    }
    if (net_end >= len) return ffm_lcm_url_fail_(why, why_len, "udpm:// LCM URL must say ?ttl=0 (missing ttl)");
    /* the query: exactly "ttl=0", nothing before, after, or twice */
    if (strcmp(url + net_end + 1, "ttl=0") != 0) {
        const char *query = url + net_end + 1;
        if (strncmp(query, "ttl=", 4) != 0 || strchr(query, '&') != NULL)
            return ffm_lcm_url_fail_(why, why_len, "udpm:// query must be exactly one parameter, ttl=0");
        return ffm_lcm_url_fail_(why, why_len, "udpm:// ttl must be exactly 0 (no datagram may leave this host)");
    }
    if (provider != NULL) *provider = FFM_LCM_URL_UDPM;
    return 0;
}

#ifdef __cplusplus
}
#endif

#endif
