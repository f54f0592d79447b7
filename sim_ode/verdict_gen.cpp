// verdict-gen: sim_ode/verdict.conf -> a C header of the verdict's thresholds, at build time.
// The config is text; the header is code. Nothing of the text reaches the header: only the five known
// keys are accepted, each exactly once, each value one finite number inside its range, and the header
// is printed from the parsed doubles (%.17g, which round-trips). Anything else fails the build with a
// line naming the file, the line and the key. The header is written to OUT.partial, checked, renamed.
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>

namespace {

struct Key {
  const char* name;
  const char* macro;
  double lo, hi;
  bool lo_open;
  const char* unit;
};

const Key kKeys[] = {
    {"capture_d0_m", "FFSIM_VERDICT_CAPTURE_D0_M", 0.0, 10.0, true, "m"},
    {"capture_theta0_deg", "FFSIM_VERDICT_CAPTURE_THETA0_DEG", 0.0, 180.0, true, "deg"},
    {"strict_d_m", "FFSIM_VERDICT_STRICT_D_M", 0.0, 10.0, true, "m"},
    {"strict_theta_deg", "FFSIM_VERDICT_STRICT_THETA_DEG", 0.0, 180.0, true, "deg"},
    {"strict_hold_s", "FFSIM_VERDICT_STRICT_HOLD_S", 0.0, 3600.0, false, "s"},
};
constexpr int kNumKeys = sizeof kKeys / sizeof kKeys[0];

[[noreturn]] void die(const std::string& msg) {
  std::fprintf(stderr, "verdict-gen: %s\n", msg.c_str());
  std::exit(2);
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r");
  if (a == std::string::npos) return "";
  return s.substr(a, s.find_last_not_of(" \t\r") - a + 1);
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 3) die("usage: verdict-gen sim_ode/verdict.conf OUT.h");
  const std::string in_path = argv[1], out_path = argv[2];
  struct stat st;
  if (stat(in_path.c_str(), &st) != 0 || !S_ISREG(st.st_mode)) die(in_path + ": not a readable regular file");
  std::ifstream in(in_path);
  if (!in) die("cannot read " + in_path);
  double value[kNumKeys];
  bool seen[kNumKeys] = {};
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string where = in_path + ":" + std::to_string(line_no);
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    line = trim(line);
    if (line.empty()) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) die(where + ": expected 'key = number', got '" + line + "'");
    const std::string key = trim(line.substr(0, eq)), text = trim(line.substr(eq + 1));
    int k = 0;
    while (k < kNumKeys && key != kKeys[k].name) ++k;
    if (k == kNumKeys) {
      die(where + ": unknown key '" + key + "' (known: capture_d0_m, capture_theta0_deg, strict_d_m, strict_theta_deg, strict_hold_s)");
    }
    if (seen[k]) die(where + ": " + key + " is given twice");
    // one token of digits, sign, point and exponent only, then strtod must consume all of it
    if (text.empty() || text.find_first_not_of("0123456789+-.eE") != std::string::npos) {
      die(where + ": " + key + " needs one number, got '" + text + "'");
    }
    char* end = nullptr;
    errno = 0;
    const double v = std::strtod(text.c_str(), &end);
    if (end == text.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(v)) die(where + ": " + key + " needs one finite number, got '" + text + "'");
    const Key& d = kKeys[k];
    if (!((d.lo_open ? v > d.lo : v >= d.lo) && v <= d.hi)) {
      char range[96];
      std::snprintf(range, sizeof range, "%s%g, %g] %s", d.lo_open ? "(" : "[", d.lo, d.hi, d.unit);
      die(where + ": " + key + " must be in " + range + ", got '" + text + "'");
    }
    value[k] = v;
    seen[k] = true;
  }
  if (in.bad()) die("cannot read " + in_path);
  for (int k = 0; k < kNumKeys; ++k) if (!seen[k]) die(in_path + ": " + kKeys[k].name + " is missing");

  std::string h =
      "/* Generated at build time by verdict-gen from sim_ode/verdict.conf; do not edit, edit the config. */\n"
      "#ifndef FFSIM_VERDICT_CONFIG_H\n#define FFSIM_VERDICT_CONFIG_H\n";
  for (int k = 0; k < kNumKeys; ++k) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "#define %s %.17g /* %s */\n", kKeys[k].macro, value[k], kKeys[k].unit);
    h += buf;
  }
  h += "#endif\n";

  const std::string tmp = out_path + ".partial";
  const int fd = open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) die("cannot create " + tmp + ": " + std::strerror(errno));
  size_t off = 0;
  bool ok = true;
  while (ok && off < h.size()) {
    const ssize_t n = write(fd, h.data() + off, h.size() - off);
    if (n < 0 && errno == EINTR) continue;
    ok = n > 0;
    if (ok) off += static_cast<size_t>(n);
  }
  ok = ok && fsync(fd) == 0;
  ok = (close(fd) == 0) && ok;
  ok = ok && std::rename(tmp.c_str(), out_path.c_str()) == 0;
  if (!ok) {
    const std::string why = std::strerror(errno);
    unlink(tmp.c_str());
    die("cannot write " + out_path + ": " + why);
  }
  return 0;
}
