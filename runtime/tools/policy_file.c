#include "policy_file.h"

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static char *read_all(const char *path)
{
    FILE *f = fopen(path, "rb");
    char *buf = NULL;
    long n;
    if (f == NULL) return NULL;
    if (fseek(f, 0, SEEK_END) == 0 && (n = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0) {
        buf = malloc((size_t)n + 1);
        if (buf != NULL && fread(buf, 1, (size_t)n, f) == (size_t)n) buf[n] = '\0';
        else { free(buf); buf = NULL; }
    }
    fclose(f);
    return buf;
}

/* The value text after "#define NAME ", or NULL. */
static const char *macro(const char *text, const char *name)
{
    char key[96];
    const char *p;
    snprintf(key, sizeof key, "#define %s ", name);
    p = strstr(text, key);
    return p ? p + strlen(key) : NULL;
}

static int macro_ulong(const char *text, const char *name, unsigned long *out)
{
    const char *v = macro(text, name);
    char *end;
    if (v == NULL) return -1;
    errno = 0;
    *out = strtoul(v, &end, 0);
    /* every FFM_POLICY_* number is a 32-bit quantity: a longer one is a corrupt header, not one to truncate */
    return (end == v || errno != 0 || *out > 0xFFFFFFFFul) ? -1 : 0;
}

/* Parse "static const float ffm_policy_NAME[...] = { v, v, ... };" into out[n]: exactly n values. */
static int array(const char *text, const char *name, float *out, size_t n, char *err, size_t cap)
{
    char key[96];
    const char *p;
    size_t i = 0;
    snprintf(key, sizeof key, "ffm_policy_%s[", name);
    p = strstr(text, key);
    if (p == NULL || (p = strchr(p, '{')) == NULL) {
        snprintf(err, cap, "array ffm_policy_%s not found", name);
        return -1;
    }
    p++;
    for (;;) {
        char *end;
        float v;
        while (*p == ' ' || *p == '\n' || *p == '\r' || *p == '\t' || *p == ',') p++;
        if (*p == '}') break;
        v = strtof(p, &end);
        if (end == p) {
            snprintf(err, cap, "array ffm_policy_%s: bad number at element %zu", name, i);
            return -1;
        }
        if (i < n) out[i] = v;
        i++;
        p = end;
        if (*p == 'f' || *p == 'F') p++;
    }
    if (i != n) {
        snprintf(err, cap, "array ffm_policy_%s has %zu values, expected %zu", name, i, n);
        return -1;
    }
    return 0;
}

int ffm_policy_file_load(ffm_policy_file *pf, const char *path, char *err, size_t cap)
{
    unsigned long ver, hash, crc, n_in, h1, h2, n_out, action;
    size_t sizes[9], total = 0, off = 0;
    const char *names[9] = {"w1", "b1", "w2", "b2", "w3", "b3", "obs_mean", "obs_std", "action_scale"};
    const float *ptr[9];
    const char *sha;
    char *text;
    int i;

    memset(pf, 0, sizeof *pf);
    text = read_all(path);
    if (text == NULL) {
        snprintf(err, cap, "cannot read %s", path);
        return -1;
    }
    if (macro_ulong(text, "FFM_POLICY_LAYOUT_VERSION", &ver) || macro_ulong(text, "FFM_POLICY_LAYOUT_HASH", &hash) ||
        macro_ulong(text, "FFM_POLICY_CRC32", &crc) || macro_ulong(text, "FFM_POLICY_OBS_DIM", &n_in) ||
        macro_ulong(text, "FFM_POLICY_HIDDEN1", &h1) || macro_ulong(text, "FFM_POLICY_HIDDEN2", &h2) ||
        macro_ulong(text, "FFM_POLICY_ACT_DIM", &n_out) || macro_ulong(text, "FFM_POLICY_ACTION", &action)) {
        snprintf(err, cap, "%s: not an exported policy header (a FFM_POLICY_* macro is missing or not a 32-bit number)", path);
        free(text);
        return -1;
    }
    {   /* ffm-act parses fp32 headers (format 1); an int8 header (format 2) is compiled in (ffm-flight POLICY=) */
        unsigned long format = 1;
        if (macro(text, "FFM_POLICY_HEADER_FORMAT") != NULL && macro_ulong(text, "FFM_POLICY_HEADER_FORMAT", &format)) {
            format = 0;
        }
        if (format != 1) {
            snprintf(err, cap, "%s: FFM_POLICY_HEADER_FORMAT %lu: ffm-act reads fp32 headers (format 1) only; "
                     "an int8 header (format 2) flies compiled in: make run POLICY=%s", path, format, path);
            free(text);
            return -1;
        }
    }
    if (n_in > FFM_MLP_MAX_IN || h1 > FFM_MLP_MAX_H1 || h2 > FFM_MLP_MAX_H2 || n_out > FFM_MLP_MAX_OUT) {
        snprintf(err, cap, "%s: dimensions %lu-%lu-%lu-%lu exceed the core's %d-%d-%d-%d", path, n_in, h1, h2,
                 n_out, FFM_MLP_MAX_IN, FFM_MLP_MAX_H1, FFM_MLP_MAX_H2, FFM_MLP_MAX_OUT);
        free(text);
        return -1;
    }
    sizes[0] = n_in * h1; sizes[1] = h1; sizes[2] = h1 * h2; sizes[3] = h2; sizes[4] = h2 * n_out;
    sizes[5] = n_out; sizes[6] = n_in; sizes[7] = n_in; sizes[8] = n_out;
    for (i = 0; i < 9; i++) total += sizes[i];
    pf->storage = malloc(total * sizeof(float));
    if (pf->storage == NULL) {
        snprintf(err, cap, "out of memory");
        free(text);
        return -1;
    }
    for (i = 0; i < 9; i++) {
        char sub[200];
        if (array(text, names[i], pf->storage + off, sizes[i], sub, sizeof sub)) {
            snprintf(err, cap, "%s: %s", path, sub);
            free(text);
            ffm_policy_file_free(pf);
            return -1;
        }
        ptr[i] = pf->storage + off;
        off += sizes[i];
    }
    sha = macro(text, "FFM_POLICY_SOURCE_SHA256");
    if (sha != NULL && *sha == '"') {
        size_t k = 0;
        for (sha++; *sha && *sha != '"' && k + 1 < sizeof pf->source_sha256; sha++) pf->source_sha256[k++] = *sha;
    }
    free(text);
    pf->policy.mlp.n_in = (int)n_in;
    pf->policy.mlp.n_h1 = (int)h1;
    pf->policy.mlp.n_h2 = (int)h2;
    pf->policy.mlp.n_out = (int)n_out;
    pf->policy.mlp.w1 = ptr[0]; pf->policy.mlp.b1 = ptr[1];
    pf->policy.mlp.w2 = ptr[2]; pf->policy.mlp.b2 = ptr[3];
    pf->policy.mlp.w3 = ptr[4]; pf->policy.mlp.b3 = ptr[5];
    pf->policy.mlp.obs_mean = ptr[6]; pf->policy.mlp.obs_std = ptr[7]; pf->policy.mlp.action_scale = ptr[8];
    pf->policy.layout_version = (int)ver;
    pf->policy.layout_hash = (uint32_t)hash;
    pf->policy.crc32 = (uint32_t)crc;
    /* what the outputs command: the core refuses a kind it does not know; the CRC covers a joint-rate kind */
    pf->policy.action = action <= 2ul ? (int)action : -1;   /* 3 and up: refused by ffm_policy_check */
    pf->policy.source_sha256 = pf->source_sha256;
    return 0;
}

void ffm_policy_file_free(ffm_policy_file *pf)
{
    if (pf == NULL) return;
    free(pf->storage);
    pf->storage = NULL;
}
