// SPDX-License-Identifier: MIT
// A deliberate data race, built only under -fsanitize=thread and registered WILL_FAIL: if the
// TSan stage ever stops detecting races (flags lost, runtime not linked), this test "passes"
// and so fails the stage.
#include <thread>

namespace {
int counter = 0;  // written by two threads without synchronisation: the race TSan must report
void bump() {
  for (int i = 0; i < 1000; ++i) counter = counter + 1;
}
}  // namespace

int main() {
  std::thread a(bump), b(bump);
  a.join();
  b.join();
  return counter > 0 ? 0 : 1;  // exit 0 without TSan; TSan exits 66 on the report
}
