/* Fault flag bits returned by the core. Any non-zero value means the torque written is the safe action
 * (zero torque). Bits OR together so one call can report every reason at once. */
#ifndef FFM_FAULTS_H
#define FFM_FAULTS_H

#define FFM_FAULT_NULL_ARG          0x0001u /* a required pointer was NULL */
#define FFM_FAULT_INPUT_NONFINITE   0x0002u /* NaN or Inf in the state / observation */
#define FFM_FAULT_INPUT_RANGE       0x0004u /* a component outside its plausible range (ffm_obs_layout.h) */
#define FFM_FAULT_INPUT_QUAT        0x0008u /* a quaternion whose norm is not nearly 1 */
#define FFM_FAULT_OUTPUT_NONFINITE  0x0010u /* the network produced NaN/Inf (corrupt weights) */
#define FFM_FAULT_OUTPUT_RANGE      0x0020u /* an action outside [-1, 1] or a torque beyond its bound */
#define FFM_FAULT_POLICY_CRC        0x0040u /* weights checksum does not match the header's */
#define FFM_FAULT_POLICY_LAYOUT     0x0080u /* header layout version/hash differ from the core's */
#define FFM_FAULT_POLICY_SHAPE      0x0100u /* header dimensions differ from the core's */
#define FFM_FAULT_POLICY_UNCHECKED  0x0200u /* runtime used before ffm_runtime_init succeeded */

#define FFM_FAULT_ANY_POLICY (FFM_FAULT_POLICY_CRC | FFM_FAULT_POLICY_LAYOUT | FFM_FAULT_POLICY_SHAPE | \
                              FFM_FAULT_POLICY_UNCHECKED)

#endif
