#include "scenario_file.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <cstdlib>
#include <fstream>
#include <set>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace ffm {

namespace {

std::vector<double> parse_numbers(const std::string& values, const std::string& where) {
  std::vector<double> out;
  std::string token;
  std::string s = values;
  for (char& c : s) if (c == ',') c = ' ';
  std::istringstream in(s);
  while (in >> token) {
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0' || !std::isfinite(v)) throw std::invalid_argument(where + ": '" + token + "' is not a finite number");
    out.push_back(v);
  }
  return out;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

}  // namespace

void apply_scenario_value(const std::string& key, const std::string& values, const std::string& where, Scenario* s) {
  const std::vector<double> v = parse_numbers(values, where + " " + key);
  auto need = [&](size_t n) {
    if (v.size() != n) throw std::invalid_argument(where + ": " + key + " needs " + std::to_string(n) + " numbers, got " + std::to_string(v.size()));
  };
  auto vec3 = [&](Vec3* out) { need(3); *out = Vec3(v[0], v[1], v[2]); };
  if (key == "initial_joint_pos") { need(kNumJoints); for (int i = 0; i < kNumJoints; ++i) s->initial_joint_pos[i] = v[i]; }
  else if (key == "target_pos") vec3(&s->target_pos);
  else if (key == "target_quat") { need(4); s->target_quat = Quat(v[0], v[1], v[2], v[3]); }
  else if (key == "target_lin_vel") vec3(&s->target_lin_vel);
  else if (key == "target_ang_vel") vec3(&s->target_ang_vel);
  else if (key == "obstacle_pos") vec3(&s->obstacle_pos);
  else if (key == "target_radius") { need(1); s->target_radius = v[0]; }
  else if (key == "obstacle_radius") { need(1); s->obstacle_radius = v[0]; }
  else {
    throw std::invalid_argument(where + ": unknown scenario key '" + key +
                                "' (known: initial_joint_pos, target_pos, target_quat, target_lin_vel, target_ang_vel, obstacle_pos, target_radius, obstacle_radius)");
  }
}

void apply_scenario_text(const std::string& text, const std::string& source, Scenario* s) {
  std::istringstream in(text);
  std::string line;
  int line_no = 0;
  std::set<std::string> seen;
  while (std::getline(in, line)) {
    ++line_no;
    const std::string where = source + ":" + std::to_string(line_no);
    const auto hash = line.find('#');
    if (hash != std::string::npos) line = line.substr(0, hash);
    line = trim(line);
    if (line.empty()) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) throw std::invalid_argument(where + ": expected 'key = values', got '" + line + "'");
    const std::string key = trim(line.substr(0, eq));
    if (!seen.insert(key).second) throw std::invalid_argument(where + ": " + key + " is given twice");
    apply_scenario_value(key, line.substr(eq + 1), where, s);
  }
  if (seen.empty()) throw std::invalid_argument(source + ": no 'key = values' line (an empty scenario is not the paper's)");
  try {
    validate(*s);
  } catch (const std::invalid_argument& e) {
    throw std::invalid_argument(source + ": " + e.what());
  }
}

void apply_scenario_file(const std::string& path, Scenario* s) {
  struct stat st;
  if (::stat(path.c_str(), &st) != 0) throw std::invalid_argument("cannot read scenario file " + path + ": " + std::strerror(errno));
  if (!S_ISREG(st.st_mode)) throw std::invalid_argument("scenario file " + path + " is not a regular file");
  if (st.st_size > (1 << 20)) throw std::invalid_argument("scenario file " + path + " is larger than 1 MiB");
  std::ifstream f(path);
  if (!f) throw std::invalid_argument("cannot read scenario file " + path);
  std::stringstream buf;
  buf << f.rdbuf();
  if (f.bad()) throw std::invalid_argument("cannot read scenario file " + path + ": read error");
  apply_scenario_text(buf.str(), path, s);
}

}  // namespace ffm
