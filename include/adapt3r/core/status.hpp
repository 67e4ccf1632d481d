// SPDX-License-Identifier: MIT
// Status: how hot paths (noexcept, allocation-free) report problems with the data they were given.
#pragma once

#include <cstdint>

namespace adapt3r {

/// Outcome of a hot-path call. Anything but `ok` means the outputs hold finite, documented
/// fallback values (never NaN); each function documents which statuses it can return.
enum class Status : std::uint8_t {
  ok = 0,
  invalid_argument,      ///< a buffer or size does not match what the call was configured for
  non_finite_input,      ///< NaN or inf where a finite number is required
  invalid_intrinsics,    ///< focal length zero, negative or non-finite
  invalid_pose,          ///< a transform that is not rigid or not finite
  no_valid_depth,        ///< every depth reading was invalid
  all_points_masked,     ///< every point was removed by the crops
  too_few_points,        ///< fewer distinct/valid points than samples requested
  task_id_out_of_range,  ///< task id outside the rows the model has
  fully_masked,          ///< a softmax/attention row had every entry masked (output row is zeros)
  index_out_of_range,    ///< an embedding index outside the table (output row is zeros)
  observation_mismatch,  ///< the observation's cameras, image size or a tensor's length differ from the model's
  missing_input,        ///< an input the model needs is absent (a proprio key, task_emb)
  non_finite_output,    ///< finite inputs overflowed to inf/NaN inside a model (outputs are zeros)
  degenerate_rotation,  ///< a 6-D rotation with a zero or (nearly) parallel pair (outputs are zeros)
};

/// True for the statuses whose outputs are finite and meaningful (the call did its job on poor
/// data): ok, too_few_points, all_points_masked, no_valid_depth, fully_masked. Every other status
/// means the outputs hold zeros.
[[nodiscard]] constexpr bool is_usable(Status s) noexcept {
  return s == Status::ok || s == Status::too_few_points || s == Status::all_points_masked ||
         s == Status::no_valid_depth || s == Status::fully_masked;
}

/// Returns the enumerator's name ("ok", "no_valid_depth", ...).
[[nodiscard]] constexpr const char* to_string(Status s) noexcept {
  switch (s) {
    case Status::ok:
      return "ok";
    case Status::invalid_argument:
      return "invalid_argument";
    case Status::non_finite_input:
      return "non_finite_input";
    case Status::invalid_intrinsics:
      return "invalid_intrinsics";
    case Status::invalid_pose:
      return "invalid_pose";
    case Status::no_valid_depth:
      return "no_valid_depth";
    case Status::all_points_masked:
      return "all_points_masked";
    case Status::too_few_points:
      return "too_few_points";
    case Status::task_id_out_of_range:
      return "task_id_out_of_range";
    case Status::fully_masked:
      return "fully_masked";
    case Status::index_out_of_range:
      return "index_out_of_range";
    case Status::observation_mismatch:
      return "observation_mismatch";
    case Status::missing_input:
      return "missing_input";
    case Status::non_finite_output:
      return "non_finite_output";
    case Status::degenerate_rotation:
      return "degenerate_rotation";
  }
  return "unknown";
}

}  // namespace adapt3r
