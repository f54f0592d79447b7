/* Observation builder: measured state (doubles, caller-owned) -> 43 floats the policy sees.
 * The only implementation: training calls it through libffm_obs.so, flight links it into the core. */
#ifndef FFM_OBS_H
#define FFM_OBS_H

#include <stddef.h>
#include <stdint.h>
#include "ffm_obs_layout.h"
#include "ffm_faults.h"

/* The measured state, one array per row of FFM_STATE_FIELDS, same names as lcmtypes/robot_state_t.lcm:
 *   double joint_pos[6], joint_vel[6], ee_pos[3], ee_quat[4], ee_lin_vel[3], ee_ang_vel[3],
 *          target_pos[3], target_quat[4], target_lin_vel[3], target_ang_vel[3], obstacle_pos[3]; */
typedef struct {
#define FFM_X(name, n, lo, hi, q) double name[n];
    FFM_STATE_FIELDS(FFM_X)
#undef FFM_X
} ffm_state;

/* FFM_OBS_OFF_<name> is where a field starts in the observation vector. */
enum {
#define FFM_X(name, n, lo, hi, q) FFM_OBS_OFF_##name, FFM_OBS_LAST_##name = FFM_OBS_OFF_##name + (n) - 1,
    FFM_STATE_FIELDS(FFM_X)
#undef FFM_X
#define FFM_X(name, lo, hi) FFM_OBS_OFF_##name,
    FFM_DERIVED_FIELDS(FFM_X)
#undef FFM_X
    FFM_OBS_DIM
};

enum {
#define FFM_X(name, n, lo, hi, q) FFM_OBS_FIELD_##name,
    FFM_STATE_FIELDS(FFM_X)
#undef FFM_X
#define FFM_X(name, lo, hi) FFM_OBS_FIELD_##name,
    FFM_DERIVED_FIELDS(FFM_X)
#undef FFM_X
    FFM_OBS_NFIELDS
};

/* Build one observation. Always writes FFM_OBS_DIM finite floats when obs is not NULL: a non-finite
 * component becomes 0 and an out-of-range one is clamped, and the returned fault bits say so (the
 * runtime then commands the safe action; training may end the episode). Quaternions are normalized
 * and sign-fixed (first non-zero component positive, i.e. w >= 0). Returns 0 when all is well. */
uint32_t ffm_obs_build(float *obs, const ffm_state *state);

/* Check an already-built observation vector (ffm-act's input, parity tests): finite and in range. */
uint32_t ffm_obs_check(const float *obs);

/* ---- C ABI for Python (ctypes) and tools: everything derives from the table above ---- */
uint32_t ffm_obs_build_batch(float *obs, const ffm_state *states, size_t n, uint32_t *faults);
int ffm_obs_dim(void);
int ffm_obs_layout_version(void);
uint32_t ffm_obs_layout_hash(void);
/* Writes the canonical layout string (what the hash is taken over) into out; returns its length, or the
 * length it would need when cap is too small (then out holds a truncated, terminated prefix). */
size_t ffm_obs_layout_string(char *out, size_t cap);
int ffm_obs_field_count(void);
const char *ffm_obs_field_name(int i);   /* NULL when i is out of range */
int ffm_obs_field_offset(int i);         /* index into the observation, -1 when out of range */
int ffm_obs_field_size(int i);           /* number of components */
int ffm_obs_field_state_offset(int i);   /* byte offset in ffm_state, -1 for derived fields */
int ffm_obs_field_is_quat(int i);
int ffm_obs_field_kind(int i);  /* FFM_KIND_PLAIN, FFM_KIND_QUAT or FFM_KIND_ANGLE (observed wrapped into [-pi, pi)) */
double ffm_obs_field_lo(int i);
double ffm_obs_field_hi(int i);
size_t ffm_state_size(void);

#endif
