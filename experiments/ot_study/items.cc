#include "experiments/ot_study/items.h"

namespace cotreg {

nlohmann::json experiment_item_or(Experiment& e, const std::string& key, const std::function<nlohmann::json()>& compute) {
  if (experiment_done(e, key)) return experiment_item(e, key);
  experiment_progress(e, key);
  experiment_append(e, key, compute());
  return experiment_item(e, key);
}

}  // namespace cotreg
