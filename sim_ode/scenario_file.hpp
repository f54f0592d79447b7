// Scenario files: `key = v1 v2 ...` lines (commas or spaces), '#' comments. Keys are the Scenario
// fields. Shared by ffsim-rollout and the simulator node so a scenario means the same thing to both.
#pragma once
#include <string>

#include "sim.hpp"

namespace ffm {

// Applies the assignments in `text` to *scenario. Throws std::invalid_argument naming the source,
// the line and the key on an unknown key, a wrong count or a non-numeric value.
void apply_scenario_text(const std::string& text, const std::string& source, Scenario* scenario);
void apply_scenario_file(const std::string& path, Scenario* scenario);
// One assignment, as from a command-line flag: key, "v1,v2,v3".
void apply_scenario_value(const std::string& key, const std::string& values, const std::string& source, Scenario* scenario);

}  // namespace ffm
