// Resumable results: one JSON object per line (JSONL), keyed by "key". A unit of work that
// already has a line is not recomputed, so an interrupted run resumes where it stopped.
#pragma once

#include <functional>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

namespace cotreg {

struct Records {
  std::string path;
  std::map<std::string, nlohmann::json> done;
  int reused = 0, computed = 0;
};

// Reads `path` if it exists (fresh = true ignores and truncates it). A malformed line (a run
// killed mid-write) is dropped with a warning on stderr.
Records records_open(const std::string& path, bool fresh);

// The record of `key`: the stored one, or compute() appended (and flushed) to the file.
const nlohmann::json& records_get(Records& r, const std::string& key, const std::function<nlohmann::json()>& compute);

// The facts of a run for run.json: the command line (shell-quoted argv), the git commit of the
// source tree (+ whether it had uncommitted changes), the UTC date, hostname, cores and CPU model.
nlohmann::json run_facts(int argc, char** argv);
std::string run_command_line(int argc, char** argv);

}  // namespace cotreg
