#include "amorph/status.h"

namespace amorph {

const char* to_string(ActStatus status) noexcept {
  switch (status) {
    case ActStatus::kOk: return "ok";
    case ActStatus::kNoLimbs: return "no_limbs";
    case ActStatus::kTooManyLimbs: return "too_many_limbs";
    case ActStatus::kTooManyRobots: return "too_many_robots";
    case ActStatus::kNonFiniteInput: return "non_finite_input";
    case ActStatus::kNonFiniteOutput: return "non_finite_output";
    case ActStatus::kNullArgument: return "null_argument";
    case ActStatus::kBadGraph: return "bad_graph";
    case ActStatus::kMissingGraph: return "missing_graph";
    case ActStatus::kTooManyChildren: return "too_many_children";
  }
  return "unknown";
}

const char* to_string(LoadError error) noexcept {
  switch (error) {
    case LoadError::kNone: return "none";
    case LoadError::kFileUnreadable: return "file_unreadable";
    case LoadError::kNotAPolicyFile: return "not_a_policy_file";
    case LoadError::kCorrupt: return "corrupt";
    case LoadError::kUnsupportedVersion: return "unsupported_version";
    case LoadError::kBadConfig: return "bad_config";
    case LoadError::kMissingTensor: return "missing_tensor";
    case LoadError::kUnexpectedTensor: return "unexpected_tensor";
    case LoadError::kShapeMismatch: return "shape_mismatch";
    case LoadError::kMisalignedTensor: return "misaligned_tensor";
    case LoadError::kChecksumMismatch: return "checksum_mismatch";
    case LoadError::kNonFiniteWeight: return "non_finite_weight";
    case LoadError::kBadArgument: return "bad_argument";
  }
  return "unknown";
}

}  // namespace amorph
