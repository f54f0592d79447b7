/* Load an exported policy header at run time (ffm-act --policy): a tool-side convenience, not part of the
 * core. It parses the header's macros and arrays into heap buffers and hands back an ffm_policy that the
 * core then checks exactly as it checks a compiled-in one (shape, layout, CRC). */
#ifndef FFM_POLICY_FILE_H
#define FFM_POLICY_FILE_H

#include "../core/ffm_policy.h"

typedef struct {
    ffm_policy policy;
    float *storage;        /* all arrays, one allocation */
    char source_sha256[72];
} ffm_policy_file;

/* Returns 0 on success; otherwise writes a message naming the problem into err and returns -1. */
int ffm_policy_file_load(ffm_policy_file *pf, const char *path, char *err, size_t err_cap);
void ffm_policy_file_free(ffm_policy_file *pf);

#endif
