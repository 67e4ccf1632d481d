// SPDX-License-Identifier: MIT
// Workspace and Arena: alignment, size accounting, rewind.
#include <doctest/doctest.h>

#include <cstdint>

#include "adapt3r/compute/workspace.hpp"

using namespace adapt3r;

TEST_CASE("workspace: WorkspaceSize predicts exactly the bytes the Arena hands out") {
  WorkspaceSize need;
  need.add<float>(3).add<double>(17).add<char>(1);
  auto ws = Workspace::create(need.bytes());
  REQUIRE(ws.ok());
  Arena arena(ws.value().memory());
  auto a = arena.allocate<float>(3);
  auto b = arena.allocate<double>(17);
  auto c = arena.allocate<char>(1);
  CHECK(reinterpret_cast<std::uintptr_t>(a.data()) % workspace_alignment == 0);
  CHECK(reinterpret_cast<std::uintptr_t>(b.data()) % workspace_alignment == 0);
  CHECK(reinterpret_cast<std::uintptr_t>(c.data()) % workspace_alignment == 0);
  CHECK(align_workspace(arena.peak_bytes()) == need.bytes());
  CHECK(arena.capacity_bytes() == need.bytes());
}

TEST_CASE("workspace: rewind frees what was allocated after the mark, reset frees everything") {
  auto ws = Workspace::create(1024);
  REQUIRE(ws.ok());
  Arena arena(ws.value().memory());
  (void)arena.allocate<float>(10);
  const auto m = arena.mark();
  auto x = arena.allocate<float>(100);
  arena.rewind(m);
  auto y = arena.allocate<float>(100);
  CHECK(x.data() == y.data());
  arena.reset();
  CHECK(arena.used_bytes() == 0);
  CHECK(arena.peak_bytes() >= 64 + 400);
}

TEST_CASE("workspace: a zero-byte workspace is valid and empty") {
  auto ws = Workspace::create(0);
  REQUIRE(ws.ok());
  CHECK(ws.value().size_bytes() == 0);
}
