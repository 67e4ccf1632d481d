// SPDX-License-Identifier: MIT
// span.hpp and the assertion handler.
#include <doctest/doctest.h>

#include <array>
#include <csetjmp>
#include <string>
#include <vector>

#include "adapt3r/config.hpp"
#include "adapt3r/core/span.hpp"

TEST_CASE("Span views containers without copying and converts to a const view") {
  std::vector<int> v{1, 2, 3, 4};
  adapt3r::Span<int> s(v);
  CHECK(s.size() == 4);
  CHECK(s.data() == v.data());
  s[1] = 20;
  CHECK(v[1] == 20);
  adapt3r::Span<const int> c = s;
  CHECK(c.subspan(1, 2)[0] == 20);
  CHECK(c.subspan(1, 2).size() == 2);
  CHECK(c.size_bytes() == 4 * sizeof(int));
  std::array<float, 3> a{};
  CHECK(adapt3r::Span<float>(a).size() == 3);
}

namespace {
std::jmp_buf g_jump;
std::string g_message;
[[noreturn]] void capture_handler(const char*, const char* message, const char*, int) {
  g_message = message;
  std::longjmp(g_jump, 1);
}
}  // namespace

TEST_CASE("a failed ADAPT3R_ASSERT calls the installed handler with the message") {
  const auto previous = adapt3r::set_assert_handler(&capture_handler);
  std::vector<int> v{1};
  adapt3r::Span<int> s(v);
  if (setjmp(g_jump) == 0) {
    (void)s[5];
    FAIL("assertion did not fire");
  }
  CHECK(g_message == "Span::operator[]: index out of range");
  adapt3r::set_assert_handler(previous);
}
