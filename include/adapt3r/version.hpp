// SPDX-License-Identifier: MIT
// adapt3r version; CMake parses the three macros below.
#pragma once

#define ADAPT3R_VERSION_MAJOR 0
#define ADAPT3R_VERSION_MINOR 1
#define ADAPT3R_VERSION_PATCH 0

namespace adapt3r {
/// Returns the library version as "MAJOR.MINOR.PATCH".
[[nodiscard]] constexpr const char* version_string() noexcept { return "0.1.0"; }
}  // namespace adapt3r
