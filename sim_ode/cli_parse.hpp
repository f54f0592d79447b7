// The command-line plumbing of the simulator's programs (ffsim-node, ffsim-rollout): one line on stderr
// and exit 2 for a bad option or a failure, and the value after an option. Each program names itself
// once (ffm_cli::program = "ffsim-node") before parsing.
#pragma once

#include <cstdio>
#include <cstdlib>
#include <string>

namespace ffm_cli {

inline const char* program = "ffsim";

// "<program>: msg" on stderr, exit status 2.
[[noreturn]] inline void die(const std::string& msg) {
  std::fprintf(stderr, "%s: %s\n", program, msg.c_str());
  std::exit(2);
}

// The value of option argv[*i] (argv[*i + 1], *i moved onto it), or die when the line ends there.
inline std::string option_value(int argc, char** argv, int* i) {
  if (*i + 1 >= argc) die(std::string("option ") + argv[*i] + " needs a value (see --help)");
  return argv[++*i];
}

}  // namespace ffm_cli
