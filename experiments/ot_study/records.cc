#include "experiments/ot_study/records.h"

#include <unistd.h>

#include <cstdio>
#include <ctime>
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

namespace {
// First line of a shell command's output ("" on failure).
std::string first_line_of(const std::string& cmd) {
  FILE* f = popen(cmd.c_str(), "r");
  if (!f) return "";
  char buf[512] = {0};
  const bool ok = std::fgets(buf, sizeof buf, f) != nullptr;
  pclose(f);
  std::string s = ok ? buf : "";
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}
}  // namespace

std::string run_command_line(int argc, char** argv) {
  std::string s;
  for (int i = 0; i < argc; ++i) {
    std::string a = argv[i];
    if (a.find_first_of(" \t'\"$|&;<>()*?") != std::string::npos) {
      std::string q = "'";
      for (char c : a) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
      a = q + "'";
    }
    s += (i ? " " : "") + a;
  }
  return s;
}

nlohmann::json run_facts(int argc, char** argv) {
  const std::string src = COTREG_SOURCE_DIR;
  char host[256] = {0};
  gethostname(host, sizeof host - 1);
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  return {{"command", run_command_line(argc, argv)},
          {"cwd", first_line_of("pwd")},
          {"commit", first_line_of("git -C '" + src + "' rev-parse HEAD 2>/dev/null")},
          {"dirty", !first_line_of("git -C '" + src + "' status --porcelain --untracked-files=no 2>/dev/null").empty()},
          {"date_utc", date},
          {"hostname", host},
          {"nproc", sysconf(_SC_NPROCESSORS_ONLN)},
          {"cpu", first_line_of("grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//'")},
          {"omp_num_threads", std::getenv("OMP_NUM_THREADS") ? std::getenv("OMP_NUM_THREADS") : ""},
          {"omp_wait_policy", std::getenv("OMP_WAIT_POLICY") ? std::getenv("OMP_WAIT_POLICY") : ""}};
}

}  // namespace cotreg
