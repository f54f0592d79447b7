// ffsim-rollout: joint torques (CSV) in, trajectory (CSV) out. For cross-checking the physics against
// another engine: one row per 0.025 s control step, the initial state first, inertial frame, SI units.
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "checked_write.hpp"
#include "cli_parse.hpp"
#include "ffsim.h"

namespace {

const char* kUsage =
    "usage: ffsim-rollout [options] < torques.csv > trajectory.csv\n"
    "\n"
    "Reads joint torques as CSV (header u1,u2,u3,u4,u5,u6; one row per 0.025 s control step; Nm,\n"
    "clamped to 6/6/6/3/3/3) and writes the free-floating trajectory as CSV, the initial state first:\n"
    "  t,base_x,base_y,base_z,base_qw,base_qx,base_qy,base_qz,q1..q6,qd1..qd6,ee_x,ee_y,ee_z,ee_qw,ee_qx,ee_qy,ee_qz\n"
    "\n"
    "options:\n"
    "  --torques FILE      read torques from FILE instead of stdin\n"
    "  --out FILE          write the trajectory to FILE instead of stdout: FILE.partial in the same folder,\n"
    "                      checked, fsynced, renamed over FILE. FILE must be absent or a regular file (a\n"
    "                      device, FIFO, directory or symlink is refused, never replaced)\n"
    "  --substep S         ODE dWorldStep size bound in seconds, (0, 1e-3] (default %g)\n"
    "  --scenario FILE     scenario file (key = values; see sim_ode/scenarios/paper.scenario)\n"
    "  --q0 a,b,c,d,e,f    initial joint angles, rad (overrides the scenario)\n"
    "  --seed N            seed of the sensor noise (default 0)\n"
    "  --urdf FILE         robot model (default: sim_ode/robot/ffm_arm.urdf)\n"
    "  --reference DT      integrate with the independent RK4 reference at step DT, (0, 0.025] s, instead of ODE\n"
    "  -h, --help          this text\n"
    "\n"
    "Every number is parsed strictly (the whole text, finite, in range). Exit status 0 when the whole\n"
    "trajectory was written, 2 with one line on stderr otherwise (nothing is left under FILE or FILE.partial).\n";

using ffm_cli::die;

std::vector<double> parse_row(const std::string& line, const std::string& where, size_t expect) {
  std::vector<double> out;
  std::string s = line;
  for (char& c : s) if (c == ',') c = ' ';
  std::istringstream in(s);
  std::string tok;
  while (in >> tok) {
    char* end = nullptr;
    const double v = std::strtod(tok.c_str(), &end);
    if (end == tok.c_str() || *end != '\0' || !std::isfinite(v)) die(where + ": '" + tok + "' is not a finite number");
    out.push_back(v);
  }
  if (out.size() != expect) die(where + ": expected " + std::to_string(expect) + " values, got " + std::to_string(out.size()));
  return out;
}

double parse_number(const std::string& opt, const std::string& v, double lo, double hi, bool lo_open) {
  char* end = nullptr;
  errno = 0;
  const double x = std::strtod(v.c_str(), &end);
  if (v.empty() || end == v.c_str() || *end != '\0' || errno == ERANGE || !std::isfinite(x)) die(opt + " needs a finite number, got '" + v + "'");
  if (!((lo_open ? x > lo : x >= lo) && x <= hi)) {
    char range[96];
    std::snprintf(range, sizeof range, "%s%g, %g]", lo_open ? "(" : "[", lo, hi);
    die(opt + " must be in " + range + ", got '" + v + "'");
  }
  return x;
}

unsigned long long parse_seed(const std::string& opt, const std::string& v) {
  if (v.empty() || v.find_first_not_of("0123456789") != std::string::npos) die(opt + " needs a non-negative integer, got '" + v + "'");
  char* end = nullptr;
  errno = 0;
  const unsigned long long x = std::strtoull(v.c_str(), &end, 10);
  if (*end != '\0' || errno == ERANGE) die(opt + " needs an integer below 2^64, got '" + v + "'");
  return x;
}

}  // namespace

int main(int argc, char** argv) {
  ffm_cli::program = "ffsim-rollout";
  std::string torques_path, out_path, scenario_path, q0_text, urdf;
  double substep = ffsim_default_substep();
  double reference_dt = 0.0;
  unsigned long long seed = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&] { return ffm_cli::option_value(argc, argv, &i); };
    if (a == "-h" || a == "--help") { std::printf(kUsage, ffsim_default_substep()); return 0; }
    else if (a == "--torques") torques_path = value();
    else if (a == "--out") out_path = value();
    else if (a == "--substep") substep = parse_number(a, value(), 0.0, 1e-3, true);
    else if (a == "--scenario") scenario_path = value();
    else if (a == "--q0") q0_text = value();
    else if (a == "--seed") seed = parse_seed(a, value());
    else if (a == "--urdf") urdf = value();
    else if (a == "--reference") reference_dt = parse_number(a, value(), 0.0, 0.025, true);
    else die("unknown option '" + a + "' (see --help)");
  }
  if (!out_path.empty()) {  // fail fast: before any work
    const std::string why = ffm_io::refuse_target(out_path);
    if (!why.empty()) die("--out: " + why);
    const std::string why_tmp = ffm_io::refuse_target(out_path + ".partial");
    if (!why_tmp.empty()) die("--out: " + why_tmp);
  }

  ffsim_config cfg;
  ffsim_default_config(&cfg);
  cfg.max_substep = substep;
  char err[512] = "";
  ffsim* sim = ffsim_create(urdf.empty() ? nullptr : urdf.c_str(), &cfg, err, sizeof err);
  if (!sim) die(err);
  ffsim_scenario sc;
  if (!scenario_path.empty()) {
    if (ffsim_load_scenario_file(scenario_path.c_str(), &sc, err, sizeof err) != FFSIM_OK) die(err);
  } else {
    ffsim_default_scenario(&sc);
  }
  if (!q0_text.empty()) {
    const std::vector<double> q0 = parse_row(q0_text, "--q0", FFSIM_NUM_JOINTS);
    for (int j = 0; j < FFSIM_NUM_JOINTS; ++j) sc.initial_joint_pos[j] = q0[j];
  }
  if (ffsim_reset(sim, &sc, seed) != FFSIM_OK) die(ffsim_last_error(sim));

  std::ifstream file;
  std::istream* in = &std::cin;
  if (!torques_path.empty()) {
    struct stat st;
    if (stat(torques_path.c_str(), &st) != 0) die("--torques: cannot read " + torques_path + ": " + std::strerror(errno));
    if (S_ISDIR(st.st_mode)) die("--torques: " + torques_path + " is a directory");
    file.open(torques_path);
    if (!file) die("--torques: cannot read " + torques_path);
    in = &file;
  }
  const std::string source = torques_path.empty() ? "stdin" : torques_path;
  std::vector<double> torques;
  std::string line;
  int line_no = 0;
  bool header_seen = false;
  while (std::getline(*in, line)) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.find_first_not_of(" \t") == std::string::npos) continue;
    if (!header_seen) {
      std::string h;
      for (char c : line) if (c != ' ' && c != '\t') h += c;
      if (h != "u1,u2,u3,u4,u5,u6") die(source + ":" + std::to_string(line_no) + ": expected the header u1,u2,u3,u4,u5,u6, got '" + line + "'");
      header_seen = true;
      continue;
    }
    const std::vector<double> row = parse_row(line, source + ":" + std::to_string(line_no), FFSIM_NUM_JOINTS);
    torques.insert(torques.end(), row.begin(), row.end());
  }
  if (in->bad()) die(source + ": read error");
  if (!header_seen) die(source + ": empty input, expected the header u1,u2,u3,u4,u5,u6");
  const int n = static_cast<int>(torques.size() / FFSIM_NUM_JOINTS);

  std::vector<ffsim_state> rows(n + 1);
  if (reference_dt > 0.0) {
    if (ffsim_reference_rollout(sim, torques.data(), n, reference_dt, rows.data()) != FFSIM_OK) die(ffsim_last_error(sim));
  } else {
    ffsim_get_state(sim, &rows[0]);
    for (int k = 0; k < n; ++k) {
      if (ffsim_step(sim, &torques[6 * k]) != FFSIM_OK) die(ffsim_last_error(sim));
      ffsim_get_state(sim, &rows[k + 1]);
    }
  }

  // The whole CSV in memory (400 rows are 100 kB), then one checked write: to stdout, or atomically to --out.
  std::string csv = "t,base_x,base_y,base_z,base_qw,base_qx,base_qy,base_qz,q1,q2,q3,q4,q5,q6,qd1,qd2,qd3,qd4,qd5,qd6,ee_x,ee_y,ee_z,ee_qw,ee_qx,ee_qy,ee_qz\n";
  char buf[64];
  for (const ffsim_state& s : rows) {
    std::snprintf(buf, sizeof buf, "%.6f", s.sim_time[0]);
    csv += buf;
    auto put = [&](const double* v, int k) {
      for (int i = 0; i < k; ++i) {
        std::snprintf(buf, sizeof buf, ",%.12g", v[i]);
        csv += buf;
      }
    };
    put(s.base_pos, 3); put(s.base_quat, 4); put(s.joint_pos, 6); put(s.joint_vel, 6); put(s.ee_pos, 3); put(s.ee_quat, 4);
    csv += "\n";
  }
  ffsim_destroy(sim);
  if (out_path.empty()) {
    if (!ffm_io::write_all(STDOUT_FILENO, csv.data(), csv.size())) die(std::string("cannot write the trajectory to stdout: ") + std::strerror(errno));
    // a regular file or a device behind stdout: its data must reach it (fsync is EINVAL on pipes, fine)
    if (fsync(STDOUT_FILENO) != 0 && errno != EINVAL && errno != EROFS) die(std::string("cannot flush stdout: ") + std::strerror(errno));
    if (close(STDOUT_FILENO) != 0) die(std::string("cannot close stdout: ") + std::strerror(errno));
  } else {
    std::string why;
    if (!ffm_io::write_file_atomic(out_path, csv, &why)) die("--out: " + why);
  }
  return 0;
}
