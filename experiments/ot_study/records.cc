#include "experiments/ot_study/records.h"

#include <fstream>
#include <iostream>

#include "common/check.h"
#include "pipeline/io/file_util.h"

namespace cotreg {

Records records_open(const std::string& path, bool fresh) {
  Records r;
  r.path = path;
  if (fresh || !io_is_file(path)) {
    std::ofstream out(path, std::ios::trunc);
    if (!out) throw Error(path + ": cannot create the records file");
    return r;
  }
  const std::string text = io_read_file(path);
  int line_no = 0;
  for (std::string_view line : io_split_lines(text)) {
    ++line_no;
    if (line.empty()) continue;
    try {
      nlohmann::json j = nlohmann::json::parse(std::string(line));
      if (!j.contains("key") || !j["key"].is_string()) continue;
      const std::string key = j["key"].get<std::string>();  // before j is moved from
      r.done[key] = std::move(j);
    } catch (const std::exception&) {
      std::cerr << path << ":" << line_no << ": dropped a malformed record (interrupted write?)\n";
    }
  }
  // Rewrite with the valid lines only, so appends never continue a torn last line.
  std::string clean;
  for (const auto& [key, j] : r.done) clean += j.dump() + "\n";
  io_write_file_atomic(path, clean);
  return r;
}

const nlohmann::json& records_get(Records& r, const std::string& key, const std::function<nlohmann::json()>& compute) {
  auto it = r.done.find(key);
  if (it != r.done.end()) {
    ++r.reused;
    return it->second;
  }
  nlohmann::json j = compute();
  j["key"] = key;
  std::ofstream out(r.path, std::ios::app);
  out << j.dump() << "\n";
  out.flush();
  if (!out) throw Error(r.path + ": cannot append a record");
  ++r.computed;
  return r.done.emplace(key, std::move(j)).first->second;
}

}  // namespace cotreg
