// Error policy, by phase (docs/errors.md says more):
//   - load and create (Policy::load_*, Session::create) check everything and return a LoadError
//     with a human-readable message; they may allocate;
//   - the hot path (Session::act*) trusts what load checked and returns a cheap ActStatus for
//     data-dependent failures only. It never throws, logs or allocates. On any status but kOk
//     the caller's output buffers are left untouched.
#pragma once

namespace amorph {

// Result of one Session::act / act_batch call.
enum class ActStatus : int {
  kOk = 0,
  kNoLimbs,            // a robot with n_limbs < 1
  kTooManyLimbs,       // a robot with more limbs than the session was created for
  kTooManyRobots,      // more robots than the session was created for
  kNonFiniteInput,     // a NaN or infinity among the tokens
  kNonFiniteOutput,    // the network produced a NaN or infinity (finite weights, huge inputs)
  kNullArgument,       // a required pointer was null
  kBadGraph,           // parents given, but not a pre-order tree (amorph/body_graph.h)
  kMissingGraph,       // a graph policy on the morphology graph called without parents
  kTooManyChildren,    // a limb has more children than the graph policy's max_children
};

// Why a policy file or a session could not be made.
enum class LoadError : int {
  kNone = 0,
  kFileUnreadable,     // the path could not be opened or read
  kNotAPolicyFile,     // too short, or the file identifier is not "AMPH"
  kCorrupt,            // the flatbuffers Verifier refused the buffer
  kUnsupportedVersion, // a newer major format version than this reader knows, or a 1.0 file
  kBadConfig,          // a configuration value out of range or inconsistent
  kMissingTensor,      // a tensor the configuration needs is absent
  kUnexpectedTensor,   // a tensor the configuration does not use, or a duplicate name
  kShapeMismatch,      // a tensor's shape or length disagrees with the configuration
  kMisalignedTensor,   // tensor data not 64-byte aligned in the file
  kChecksumMismatch,   // the file's (or the weights') CRC-32 differs from the stored one
  kNonFiniteWeight,    // a NaN or infinity among the weights
  kBadArgument,        // Session::create with sizes out of range
};

// Short stable names ("too_many_limbs", "checksum_mismatch"): for logs and the CLI.
const char* to_string(ActStatus status) noexcept;
const char* to_string(LoadError error) noexcept;

}  // namespace amorph
