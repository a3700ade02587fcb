// Test helpers: locate the fixtures written by tests/fixtures/gen_ot_coupled.py and read their
// .npy arrays (ot/npy.h) and params.json.
#pragma once

#include "common/check.h"
#include "ot/npy.h"

#include <nlohmann/json.hpp>

#include <cstdint>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace cotreg::ot::testing {

using ot::npy_matrix;
using ot::npy_vector;

inline std::string fixture_dir(const std::string& name) {
  return std::string(COTREG_SOURCE_DIR) + "/tests/fixtures/ot/" + name;
}

inline nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  COTREG_CHECK(in, "read_json: cannot open " << path);
  return nlohmann::json::parse(in);
}

}  // namespace cotreg::ot::testing
