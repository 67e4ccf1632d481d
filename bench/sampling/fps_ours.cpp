// SPDX-License-Identifier: MIT
// adapt3r's side of bench/compare_fps.py: times FarthestPointSampler on a cloud file.
//
// Also runs the naive loop, and writes the indices, so every library runs on the same bytes in
// the same run.
//
// Usage: fps_ours <cloud.bin> <count> <repeats> <float|double> <automatic|brute_force|pruned|naive>
//                 <start_index> <out_indices.bin>
// cloud.bin: int64 n, int64 dims, then n * dims float32, row-major.
// Prints one JSON line: {"min_ms": ..., "median_ms": ..., "path": "...", "distinct": ...}.
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "adapt3r/sampling/farthest_point_sampler.hpp"
#include "naive_fps.hpp"

// Thread CPU time: robust to other processes preempting the run (the machine may be shared).
static double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
}

namespace {

const char* path_name(adapt3r::sampling::FpsPath p) {
  switch (p) {
    case adapt3r::sampling::FpsPath::automatic:
      return "automatic";
    case adapt3r::sampling::FpsPath::brute_force:
      return "brute_force";
    case adapt3r::sampling::FpsPath::pruned:
      return "pruned";
    case adapt3r::sampling::FpsPath::generic:
      return "generic";
  }
  return "?";
}

template <class Scalar>
int run(const std::vector<float>& raw, std::ptrdiff_t n, std::ptrdiff_t dims, std::ptrdiff_t count,
        int repeats, const std::string& path, std::ptrdiff_t start, const char* out_file) {
  using namespace adapt3r::sampling;
  const std::vector<Scalar> pts(raw.begin(), raw.end());  // float -> double is exact
  std::vector<std::int64_t> idx(static_cast<std::size_t>(count));
  std::vector<double> ms, cpu;
  FpsPath ran = FpsPath::automatic;
  std::ptrdiff_t distinct = -1;
  FarthestPointSampler<Scalar> fps(n, dims);
  std::vector<Scalar> dist(static_cast<std::size_t>(n));
  FpsOptions o;
  o.start_index = start;
  if (path == "brute_force") o.path = FpsPath::brute_force;
  if (path == "pruned") o.path = FpsPath::pruned;
  for (int r = 0; r < repeats; ++r) {
    const double c0 = thread_cpu_ms();
    const auto t0 = std::chrono::steady_clock::now();
    if (path == "naive") {
      fps_bench::naive_fps(pts.data(), n, dims, dims, count, start, idx.data(), dist.data());
    } else {
      const FpsResult res = fps.sample(PointsView<Scalar>(pts.data(), n, dims, dims), count,
                                       adapt3r::Span<std::int64_t>(idx), o);
      if (!res.ok()) return 7;
      ran = res.path;
      distinct = res.distinct_found;
    }
    const auto t1 = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    cpu.push_back(thread_cpu_ms() - c0);
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  std::FILE* out = std::fopen(out_file, "wb");
  if (out == nullptr) return 6;
  std::fwrite(idx.data(), sizeof(std::int64_t), idx.size(), out);
  std::fclose(out);
  std::printf(
      "{\"min_ms\": %.6f, \"median_ms\": %.6f, \"cpu_min_ms\": %.6f, \"path\": \"%s\", "
      "\"distinct\": %lld}\n",
      ms.front(), ms[ms.size() / 2], cpu.front(), path == "naive" ? "naive" : path_name(ran),
      static_cast<long long>(distinct));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 8) {
    std::fprintf(stderr,
                 "usage: fps_ours <cloud.bin> <count> <repeats> <float|double> "
                 "<automatic|brute_force|pruned|naive> <start> <out.bin>\n");
    return 2;
  }
  std::FILE* f = std::fopen(argv[1], "rb");
  if (f == nullptr) return 3;
  std::int64_t header[2];
  if (std::fread(header, sizeof(header), 1, f) != 1) return 4;
  std::vector<float> raw(static_cast<std::size_t>(header[0] * header[1]));
  if (std::fread(raw.data(), sizeof(float), raw.size(), f) != raw.size()) return 5;
  std::fclose(f);
  const std::ptrdiff_t count = std::atol(argv[2]);
  const int repeats = std::atoi(argv[3]);
  const std::string scalar = argv[4], path = argv[5];
  const std::ptrdiff_t start = std::atol(argv[6]);
  if (scalar == "double")
    return run<double>(raw, header[0], header[1], count, repeats, path, start, argv[7]);
  return run<float>(raw, header[0], header[1], count, repeats, path, start, argv[7]);
}
