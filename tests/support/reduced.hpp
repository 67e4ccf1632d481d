// SPDX-License-Identifier: MIT
// Test support: whether the whole-policy suites run at reduced sizes (ADAPT3R_TEST_REDUCED, on in
// cross builds, which CI runs under qemu-user). Reduced, they keep every claim and change only
// the sizes: the encoder suites run the 64x64 end-to-end fixtures (h120_pos_ln, mimicgen_none:
// fp16 and native paths, exact stages bit for bit) instead of all four and one pooling pass per
// thread in the shared-extractor test instead of five, the head suite runs the small fixture
// heads (ACT, BAKU, and the small Diffusion Policy UNet in float as well as in double), and the
// policy suites run the demo models at 32x32 on the sample observation subsampled to 32x32, with
// smaller heads (policy_test_support.hpp); the FPS pruned-path comparison runs 5000-point clouds
// instead of 20000.
#pragma once

namespace adapt3r::test {
#if defined(ADAPT3R_TEST_REDUCED) && ADAPT3R_TEST_REDUCED
inline constexpr bool kReduced = true;
#else
inline constexpr bool kReduced = false;
#endif
}  // namespace adapt3r::test
