#include "pipeline/eval/eval_experiment.h"

#include <sys/stat.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>
#ifdef COTREG_HAVE_OPENMP
#include <omp.h>
#endif

#include "common/check.h"
#include "common/parallel.h"
#include "common/process_init.h"
#include "pipeline/io/datasets.h"
#include "pipeline/io/file_util.h"
#include "pipeline/model/model_io.h"

namespace cotreg {

namespace {
std::string source_dir() {
#ifdef COTREG_SOURCE_DIR
  return COTREG_SOURCE_DIR;
#else
  return ".";
#endif
}

std::string shell_output(const std::string& cmd) {
  std::string out;
  if (FILE* p = ::popen(cmd.c_str(), "r")) {
    char buf[256];
    while (std::fgets(buf, sizeof buf, p)) out += buf;
    ::pclose(p);
  }
  while (!out.empty() && (out.back() == '\n' || out.back() == '\r' || out.back() == ' '))
    out.pop_back();
  return out;
}

}  // namespace

std::string run_facts_utc_now() {
  const std::time_t t = std::time(nullptr);
  char buf[32];
  std::tm tm{};
  ::gmtime_r(&t, &tm);
  std::strftime(buf, sizeof buf, "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

namespace {

void make_dirs(const std::string& path) {
  for (size_t k = 1; k <= path.size(); ++k)
    if (k == path.size() || path[k] == '/') ::mkdir(path.substr(0, k).c_str(), 0755);
  if (!io_is_dir(path)) throw Error(path + ": cannot create the results folder");
}

}  // namespace

std::string run_facts_git_commit() {
  const std::string c = shell_output("git -C '" + source_dir() + "' rev-parse HEAD 2>/dev/null");
  return c.size() == 40 ? c : "unknown";
}

bool run_facts_git_dirty() {
  // experiments/results/ is excluded: a run's own outputs (and the earlier experiments of
  // run_all.sh) are not a change to the code that produced them. --no-optional-locks: status
  // would otherwise rewrite the index under .git/index.lock, which a git command of the user's
  // running beside would find taken (and a status killed mid-write, e.g. past `ulimit -f`, left).
  return !shell_output("git --no-optional-locks -C '" + source_dir() +
                       "' status --porcelain --untracked-files=no -- . "
                       "':(exclude)experiments/results' 2>/dev/null")
              .empty();
}

nlohmann::json run_facts_machine() {
  std::string cpu = "unknown";
  std::ifstream info("/proc/cpuinfo");  // a /proc file has no size: read it as a stream
  for (std::string line; std::getline(info, line);) {
    if (line.rfind("model name", 0) == 0 && line.find(':') != std::string::npos) {
      cpu = line.substr(line.find(':') + 2);
      break;
    }
  }
  char host[256] = {0};
  ::gethostname(host, sizeof host - 1);
  int omp_threads = 1;
#ifdef COTREG_HAVE_OPENMP
  omp_threads = omp_get_max_threads();
#endif
  std::string uname_s;
  struct utsname u;
  if (::uname(&u) == 0) uname_s = std::string(u.sysname) + " " + u.release + " " + u.machine;
  std::string load;
  std::ifstream loadavg("/proc/loadavg");
  for (int i = 0; i < 3 && loadavg; ++i) {
    std::string f;
    if (loadavg >> f) load += (i ? " " : "") + f;
  }
  return {{"nproc", static_cast<int>(::sysconf(_SC_NPROCESSORS_ONLN))},
          {"hardware_concurrency", std::thread::hardware_concurrency()},
          {"omp_threads", omp_threads},
          {"cpu_model", cpu},
          {"hostname", host},
          {"uname", uname_s},
          {"load_average", load},
          {"date_utc", run_facts_utc_now()}};
}

std::string eval_experiment_default_out(const std::string& name, bool full) {
  return source_dir() + "/experiments/results/" + name + (full ? "_full" : "");
}

void eval_experiment_add_options(CLI::App& app, EvalExperimentArgs* a, EvalTableOptions* o) {
  app.add_option("--data", a->data,
                 "dataset (any layout cotreg eval accepts), or a data root holding 3dmatch/ (default: "
                 "COTREG_DATA_DIR, i.e. its 3dmatch pairs)");
  app.add_option("--model", a->model,
                 "COTReg model file (default: the last models/cotreg-*.bin in name order)");
  app.add_option("--out", a->out,
                 "results folder (default: experiments/results/" + a->name + ", " + a->name +
                     "_full with --full)");
  app.add_option("--limit", a->limit, "first N pairs only (0 = all)")->capture_default_str();
  app.add_flag("--fresh", a->fresh, "start over instead of resuming from <out>/pairs.jsonl");
  app.add_flag(
      "--full", a->full,
      "full scale: RANSAC runs all --max-iterations (confidence 1, as the peers call Open3D)");
  app.add_option("--threads", a->threads, "OpenMP threads (0 = OMP_NUM_THREADS / all)")
      ->capture_default_str();
  app.add_option("--max-iterations", o->ransac.max_iterations, "RANSAC iterations")
      ->capture_default_str();
  app.add_option("--seed", o->ransac.seed, "RANSAC seed")->capture_default_str();
}

EvalExperimentRun eval_experiment_run(EvalExperimentArgs a, EvalTableOptions o,
                                      const std::string& command) {
  COTREG_CHECK(!a.name.empty(), "experiment: name must be set");
  set_thread_count(a.threads);
  if (a.data.empty()) a.data = COTREG_DATA_DIR;
  // The shared data root (what `make experiments` passes to every experiment) means its 3dmatch/.
  if (io_is_file(a.data + "/3dmatch/pairs.txt")) a.data += "/3dmatch";
  if (a.model.empty()) a.model = eval_find_shipped_model();
  if (a.out.empty()) a.out = eval_experiment_default_out(a.name, a.full);
  if (a.full) o.ransac.confidence = 1.0;
  o.validate();
  std::unique_ptr<CotregModel> model;
  if (!a.model.empty()) {
    model = std::make_unique<CotregModel>(cotreg_model_load(a.model));
  } else {
    std::cerr << a.name << ": no models/cotreg-*.bin found: FPFH rows only\n";
    o.matchers.clear();
  }
  const Dataset ds = dataset_open(a.data);
  make_dirs(a.out);

  nlohmann::json config = eval_table_config(a.data, a.model, o);
  EvalRunOptions run;
  run.jsonl = a.out + "/pairs.jsonl";
  run.fresh = a.fresh;
  run.limit = a.limit;
  const bool tty = ::isatty(STDERR_FILENO);
  run.progress = [&](int done, int total, const std::string& label) {
    std::fprintf(stderr, "%s%s: %d/%d %s%s", tty ? "\r\033[K" : "", a.name.c_str(), done, total,
                 label.c_str(), tty && done < total ? "" : "\n");
    std::fflush(stderr);
  };
  const auto t0 = std::chrono::steady_clock::now();
  EvalExperimentRun r;
  r.records = eval_table_run(ds, model.get(), o, config, run);
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  r.groups = eval_table_summarise(r.records, o);
  r.meta.dataset = a.data;
  r.meta.command = command;
  if (!a.model.empty()) {
    const std::string file = a.model.substr(a.model.find_last_of('/') + 1);
    r.meta.model_name = file.substr(0, file.find_last_of('.'));
  }
  // experiments/common's run.json keys (run_json_write there), then this driver's own.
  const nlohmann::json facts = {{"experiment", a.name},
                                {"command", command},
                                {"cwd", std::filesystem::current_path().string()},
                                {"git_commit", run_facts_git_commit()},
                                {"git_dirty", run_facts_git_dirty()},
                                {"config", config},
                                {"seed", o.ransac.seed},
                                {"data_dir", a.data},
                                {"model", a.model},
                                {"full", a.full},
                                {"machine", run_facts_machine()},
                                {"pairs", r.records.size()},
                                {"wall_s_this_invocation", wall}};
  io_write_file_atomic(a.out + "/run.json", facts.dump(1) + "\n");
  io_write_file_atomic(a.out + "/table.json", eval_table_json(r.groups, r.meta, o).dump(1) + "\n");
  io_write_file_atomic(a.out + "/table.md", eval_table_markdown(r.groups, r.meta, o));
  r.args = a;
  r.opts = o;
  for (const auto& rec : r.records)
    if (!rec.error.empty())
      std::cerr << a.name << ": pair " << rec.index << " (" << rec.source << "): " << rec.error
                << "\n";
  return r;
}

int eval_experiment_report(const EvalExperimentRun& run, const std::string& title,
                           const std::string& figures, int tables) {
  std::string md = "# " + title + "\n\nRegenerate: `" + run.meta.command +
                   "` (run facts, commit and machine: `run.json`; per pair: `pairs.jsonl`).\n\n" +
                   figures + "\n";
  // The tables' headings one level down, under the experiment's title.
  const std::string tables_md = eval_table_markdown(run.groups, run.meta, run.opts, tables);
  for (const std::string_view line : io_split_lines(tables_md))
    md += (line.rfind('#', 0) == 0 ? "#" : "") + std::string(line) + "\n";
  io_write_file_atomic(run.args.out + "/results.md", md);
  std::cout << md << "\nwrote " << run.args.out << "/results.md\n";
  for (const auto& r : run.records)
    if (!r.error.empty()) return 1;
  return 0;
}

int eval_experiment_main(const char* name, const std::function<int()>& body) {
  ignore_file_size_signal();  // a write past `ulimit -f` fails with a message
                              // (common/process_init.h)
  try {
    return body();
  } catch (const std::exception& e) {
    std::cerr << name << ": error: " << e.what() << "\n";
    return 1;
  }
}

}  // namespace cotreg
