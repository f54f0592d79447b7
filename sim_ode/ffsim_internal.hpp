// What the C ABI's opaque handle holds; shared by the ABI's translation units only.
#pragma once
#include <memory>
#include <string>

#include "episode_metrics.hpp"
#include "ffsim.h"
#include "robot_model.hpp"
#include "sim.hpp"

struct ffsim {
  ffm::RobotModel model;
  std::unique_ptr<ffm::Simulator> sim;
  ffm::EpisodeMetrics metrics;
  std::string error;
};

ffm::SimConfig ffsim_to_config(const ffsim_config& c);
ffm::Scenario ffsim_to_scenario(const ffsim_scenario& s);
