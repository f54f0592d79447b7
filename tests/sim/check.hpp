// The one CHECK of the simulator's C++ tests (tests/sim/test_*.cpp): a failed check prints where and what
// and is counted; check_summary() prints the tally under the test's name and gives main's exit status.
// Each test is one translation unit, so the counter lives here.
#ifndef FFM_TESTS_SIM_CHECK_HPP
#define FFM_TESTS_SIM_CHECK_HPP

#include <cstdio>

namespace {

int failures = 0;

#define CHECK(cond)                                                                         \
  do {                                                                                      \
    if (!(cond)) {                                                                          \
      std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);       \
      ++failures;                                                                           \
    }                                                                                       \
  } while (0)

// 1 (and the count on stderr) when any check failed, else 0 (and "all checks passed" on stdout).
int check_summary(const char* name) {
  if (failures) {
    std::fprintf(stderr, "%s: %d check(s) failed\n", name, failures);
    return 1;
  }
  std::printf("%s: all checks passed\n", name);
  return 0;
}

}  // namespace

#endif  // FFM_TESTS_SIM_CHECK_HPP
