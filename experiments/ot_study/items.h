// Resume helper over the experiments framework (experiments/common/experiment.h): the finished
// item of `key`, or compute() appended to items.jsonl. Returned by value: e.items may grow.
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>

#include "experiments/common/experiment.h"

namespace cotreg {

nlohmann::json experiment_item_or(Experiment& e, const std::string& key, const std::function<nlohmann::json()>& compute);

}  // namespace cotreg
