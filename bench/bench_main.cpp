// SPDX-License-Identifier: MIT
// Shared main for adapt3r benchmarks: records how the binary was built next to every result.
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <string>
#include <thread>

#include "adapt3r/version.hpp"

int main(int argc, char** argv) {
  benchmark::AddCustomContext("adapt3r", adapt3r::version_string());
  benchmark::AddCustomContext("eigen_simd", Eigen::SimdInstructionSetsInUse());
  benchmark::AddCustomContext("build_type", ADAPT3R_BENCH_BUILD_TYPE);
  benchmark::AddCustomContext("cxx_flags", ADAPT3R_BENCH_CXX_FLAGS);
  benchmark::AddCustomContext("march_native", ADAPT3R_BENCH_NATIVE ? "yes" : "no");
#if defined(__clang__)
  benchmark::AddCustomContext("compiler", std::string("clang ") + __clang_version__);
#elif defined(__GNUC__)
  benchmark::AddCustomContext("compiler", std::string("gcc ") + __VERSION__);
#endif
  benchmark::AddCustomContext("hardware_threads",
                              std::to_string(std::thread::hardware_concurrency()));
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
