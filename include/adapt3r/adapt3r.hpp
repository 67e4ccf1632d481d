// SPDX-License-Identifier: MIT
// Umbrella header: includes every public adapt3r header and nothing else.
// (tests/cmake/check_umbrella.cmake fails the build if a public header is missing here.)
#pragma once

// core
#include "adapt3r/config.hpp"
#include "adapt3r/version.hpp"
#include "adapt3r/core/float16.hpp"
#include "adapt3r/core/result.hpp"
#include "adapt3r/core/span.hpp"
#include "adapt3r/core/status.hpp"

// io
#include "adapt3r/io/dtype.hpp"
#include "adapt3r/io/json.hpp"
#include "adapt3r/io/safetensors.hpp"
#include "adapt3r/io/safetensors_writer.hpp"

// model files
#include "adapt3r/model/config_reader.hpp"
#include "adapt3r/model/weight_store.hpp"

// camera and geometry

// sampling

// compute and nn
