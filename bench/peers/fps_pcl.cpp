// SPDX-License-Identifier: MIT
// Times PCL 1.13's FarthestPointSampling on a cloud file written by bench/compare_fps.py.
//
// Uses the precompiled PointXYZ instantiation Debian ships; writes the selected indices.
//
// Usage: fps_pcl <cloud.bin> <count> <repeats> <seed> <out_indices.bin>
// cloud.bin: int64 n, int64 dims (= 3), then n * 3 float32, row-major.
// Prints one JSON line: {"min_ms": ..., "median_ms": ..., "first": <start index>}.
#include <pcl/filters/farthest_point_sampling.h>
#include <pcl/point_cloud.h>
#include <pcl/point_types.h>
#include <time.h>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <vector>

// Thread CPU time: robust to other processes preempting the run (the machine may be shared).
static double thread_cpu_ms() {
  timespec t{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<double>(t.tv_sec) * 1e3 + static_cast<double>(t.tv_nsec) * 1e-6;
}

int main(int argc, char** argv) {
  if (argc != 6) {
    std::fprintf(stderr, "usage: fps_pcl <cloud.bin> <count> <repeats> <seed> <out.bin>\n");
    return 2;
  }
  std::FILE* f = std::fopen(argv[1], "rb");
  if (f == nullptr) return 3;
  std::int64_t header[2];
  if (std::fread(header, sizeof(header), 1, f) != 1 || header[1] != 3) return 4;
  const auto n = static_cast<std::size_t>(header[0]);
  std::vector<float> xyz(n * 3);
  if (std::fread(xyz.data(), sizeof(float), xyz.size(), f) != xyz.size()) return 5;
  std::fclose(f);

  pcl::PointCloud<pcl::PointXYZ>::Ptr cloud(new pcl::PointCloud<pcl::PointXYZ>);
  cloud->resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    (*cloud)[i].x = xyz[3 * i];
    (*cloud)[i].y = xyz[3 * i + 1];
    (*cloud)[i].z = xyz[3 * i + 2];
  }
  const auto count = static_cast<unsigned>(std::strtoul(argv[2], nullptr, 10));
  const int repeats = std::atoi(argv[3]);
  const auto seed = static_cast<unsigned>(std::strtoul(argv[4], nullptr, 10));

  pcl::FarthestPointSampling<pcl::PointXYZ> fps;
  fps.setInputCloud(cloud);
  fps.setSample(count);
  fps.setSeed(seed);
  pcl::Indices indices;
  std::vector<double> ms, cpu;
  for (int r = 0; r < repeats; ++r) {
    indices.clear();
    const double c0 = thread_cpu_ms();
    const auto t0 = std::chrono::steady_clock::now();
    fps.filter(indices);
    const auto t1 = std::chrono::steady_clock::now();
    ms.push_back(std::chrono::duration<double, std::milli>(t1 - t0).count());
    cpu.push_back(thread_cpu_ms() - c0);
  }
  std::sort(ms.begin(), ms.end());
  std::sort(cpu.begin(), cpu.end());
  std::FILE* out = std::fopen(argv[5], "wb");
  if (out == nullptr) return 6;
  std::vector<std::int64_t> idx(indices.begin(), indices.end());
  std::fwrite(idx.data(), sizeof(std::int64_t), idx.size(), out);
  std::fclose(out);
  std::printf("{\"min_ms\": %.6f, \"median_ms\": %.6f, \"cpu_min_ms\": %.6f, \"first\": %lld}\n",
              ms.front(), ms[ms.size() / 2], cpu.front(),
              static_cast<long long>(idx.empty() ? -1 : idx[0]));
  return 0;
}
