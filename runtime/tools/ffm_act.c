/* ffm-act: observation vectors on stdin, one per line, numbers separated by commas and/or spaces;
 * prints the policy's 6 outputs of each (joint torques in Nm, or joint rates in rad/s for a joint-rate policy), one
 * line per vector. For scripting, debugging a header and
 * parity checks. See `ffm-act --help`. */
#include <ctype.h>
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "../core/ffm_policy.h"
#include "policy_file.h"

#define MAX_LINE 65536
#define MAX_VALUES 64

static const char usage[] =
    "usage: ffm-act [--policy HEADER.h] [--state] [--faults] [--info] < input\n"
    "\n"
    "Reads one vector per line from stdin (numbers separated by commas and/or spaces; blank lines and\n"
    "lines starting with '#' are skipped) and prints the action of each as 6 numbers, one line each: torques\n"
    "in Nm, or for a joint-rate policy (FFM_POLICY_ACTION 1, the shipped default) joint rates in rad/s\n"
    "(FFM_POLICY_ACTION 2: rad/s to add to hold-avoid's own task rates, which ffm-act does not compute).\n"
    "\n"
    "  --policy H  use the exported header H (parsed at run time and checked like the compiled-in one:\n"
    "              layout version and hash, dimensions, CRC-32) instead of the compiled-in policy\n"
    "  --state     lines are measured states (41 values in ffm_state order: joint_pos[6] joint_vel[6]\n"
    "              ee_pos[3] ee_quat[4] ee_lin_vel[3] ee_ang_vel[3] target_pos[3] target_quat[4]\n"
    "              target_lin_vel[3] target_ang_vel[3] obstacle_pos[3]) run through the observation\n"
    "              builder, instead of 43-value observation vectors\n"
    "  --faults    append the core's fault bits (hex) as a 7th column\n"
    "  --info      print the policy's provenance and checks, then exit\n"
    "\n"
    "A guarded input (NaN, Inf, out of the plausible range) gives the safe action (zeros) and a note on\n"
    "stderr; a line that is not a vector of the right length is an error naming the line (exit 1).\n"
    "Exit: 0 ok, 1 bad input line, 2 usage error or a policy that fails its checks, 3 the output could not be\n"
    "written (a full disk, a closed pipe): every write and the final flush and close are checked.\n";

/* Flushes and closes stdout; 0, or 3 with a message when any write to it failed. */
static int finish_output(void)
{
    int failed = fflush(stdout) != 0;
    int err = errno;
    failed |= ferror(stdout) != 0;
    if (fclose(stdout) != 0) { failed = 1; err = errno; }
    if (!failed) return 0;
    fprintf(stderr, "ffm-act: cannot write the output to stdout (%s)\n", err ? strerror(err) : "write error");
    return 3;
}

/* Parses up to MAX_VALUES numbers; returns the count, or -1 with *bad pointing at the offending token. */
static int parse_line(double *v, char *line, char **bad)
{
    int n = 0;
    char *p = line;
    for (;;) {
        char *end;
        while (*p == ',' || isspace((unsigned char)*p)) p++;
        if (*p == '\0') return n;
        if (n == MAX_VALUES) { *bad = p; return -1; }
        errno = 0;
        v[n] = strtod(p, &end);
        if (end == p || (*end != '\0' && *end != ',' && !isspace((unsigned char)*end))) { *bad = p; return -1; }
        n++;
        p = end;
    }
}

int main(int argc, char **argv)
{
    static char line[MAX_LINE];
    static ffm_runtime rt; /* 3 KiB workspace: static in the tool, caller-owned as the core wants */
    ffm_policy_file pf;
    const ffm_policy *policy = ffm_policy_compiled();
    const char *policy_path = NULL;
    int state_mode = 0, show_faults = 0, info = 0, i, rc = 0;
    long lineno = 0;
    uint32_t init;

    for (i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--help") || !strcmp(argv[i], "-h")) { fputs(usage, stdout); return finish_output(); }
        else if (!strcmp(argv[i], "--policy") && i + 1 < argc) policy_path = argv[++i];
        else if (!strcmp(argv[i], "--state")) state_mode = 1;
        else if (!strcmp(argv[i], "--faults")) show_faults = 1;
        else if (!strcmp(argv[i], "--info")) info = 1;
        else { fprintf(stderr, "ffm-act: unknown argument '%s'\n%s", argv[i], usage); return 2; }
    }
    if (policy_path != NULL) {
        char err[512];
        if (ffm_policy_file_load(&pf, policy_path, err, sizeof err) != 0) {
            fprintf(stderr, "ffm-act: %s\n", err);
            return 2;
        }
        policy = &pf.policy;
    }
    init = ffm_runtime_init(&rt, policy);
    if (info || init != 0) {
        FILE *o = init ? stderr : stdout;
        fprintf(o, "policy: %s\n", policy_path ? policy_path : "compiled-in");
        fprintf(o, "source checkpoint sha256: %s\n", policy->source_sha256 ? policy->source_sha256 : "?");
        fprintf(o, "dims: %d-%d-%d-%d\n", policy->mlp.n_in, policy->mlp.n_h1, policy->mlp.n_h2, policy->mlp.n_out);
        fprintf(o, "layout: header v%d 0x%08lx, core v%d 0x%08lx\n", policy->layout_version,
                (unsigned long)policy->layout_hash, FFM_OBS_LAYOUT_VERSION, (unsigned long)ffm_obs_layout_hash());
        fprintf(o, "crc32: header 0x%08lx, computed 0x%08lx\n", (unsigned long)policy->crc32,
                (unsigned long)ffm_policy_crc32(policy));
        if (init != 0) {
            fprintf(stderr, "ffm-act: policy fails its start-up checks (fault 0x%04lx:%s%s%s)\n", (unsigned long)init,
                    init & FFM_FAULT_POLICY_CRC ? " checksum mismatch" : "",
                    init & FFM_FAULT_POLICY_LAYOUT ? " layout mismatch" : "",
                    init & FFM_FAULT_POLICY_SHAPE ? " bad shape or constants" : "");
            if (policy_path) ffm_policy_file_free(&pf);
            return 2;
        }
        if (policy_path) ffm_policy_file_free(&pf);
        return finish_output();
    }

    while (fgets(line, sizeof line, stdin) != NULL) {
        double v[MAX_VALUES];
        float torque[FFM_ACT_DIM];
        char *bad = NULL, *p = line;
        int n, want = state_mode ? (int)(sizeof(ffm_state) / sizeof(double)) : FFM_OBS_DIM;
        uint32_t faults;
        lineno++;
        if (strchr(line, '\n') == NULL && !feof(stdin)) {
            fprintf(stderr, "ffm-act: line %ld: longer than %d characters\n", lineno, MAX_LINE - 1);
            rc = 1;
            break;
        }
        while (isspace((unsigned char)*p)) p++;
        if (*p == '\0' || *p == '#') continue;
        n = parse_line(v, p, &bad);
        if (n < 0) {
            char tok[32];
            size_t k = 0;
            while (bad[k] && bad[k] != ',' && !isspace((unsigned char)bad[k]) && k + 1 < sizeof tok) { tok[k] = bad[k]; k++; }
            tok[k] = '\0';
            fprintf(stderr, "ffm-act: line %ld: not a number: '%s'\n", lineno, tok);
            rc = 1;
            break;
        }
        if (n != want) {
            fprintf(stderr, "ffm-act: line %ld: expected %d values (%s), got %d\n", lineno, want,
                    state_mode ? "a state" : "an observation", n);
            rc = 1;
            break;
        }
        if (state_mode) {
            ffm_state s;
            memcpy(&s, v, sizeof s); /* ffm_state is exactly 41 doubles in table order */
            faults = ffm_act(torque, &rt, &s);
        } else {
            float obs[FFM_OBS_DIM];
            for (i = 0; i < FFM_OBS_DIM; i++) obs[i] = (float)v[i];
            /* a double beyond float range would become Inf here: the guard then flags it */
            faults = ffm_act_obs(torque, &rt, obs);
        }
        if (faults != 0)
            fprintf(stderr, "ffm-act: line %ld: fault 0x%04lx: safe action (zero torque)\n", lineno,
                    (unsigned long)faults);
        {
            int bad_write = 0;
            for (i = 0; i < FFM_ACT_DIM; i++) bad_write |= printf(i ? " %.9g" : "%.9g", (double)torque[i]) < 0;
            if (show_faults) bad_write |= printf(" 0x%04lx", (unsigned long)faults) < 0;
            bad_write |= putchar('\n') == EOF;
            if (bad_write || ferror(stdout)) break;   /* reported by finish_output below */
        }
    }
    if (ferror(stdin)) { fprintf(stderr, "ffm-act: read error on stdin\n"); rc = 1; }
    if (policy_path) ffm_policy_file_free(&pf);
    {
        int out = finish_output();
        return out != 0 ? out : rc;
    }
}
