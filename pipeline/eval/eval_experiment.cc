#include "pipeline/eval/eval_experiment.h"

#include <sys/stat.h>
#include <sys/utsname.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <ctime>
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
  while (!out.empty() && (out.back() == '\n' || out.back() == ' ')) out.pop_back();
  return out;
}

void make_dirs(const std::string& path) {
  for (size_t k = 1; k <= path.size(); ++k)
    if (k == path.size() || path[k] == '/') ::mkdir(path.substr(0, k).c_str(), 0755);
  if (!io_is_dir(path)) throw Error(path + ": cannot create the results folder");
}

nlohmann::json machine_facts() {
  nlohmann::json m;
  struct utsname u;
  if (::uname(&u) == 0) m["uname"] = std::string(u.sysname) + " " + u.release + " " + u.machine;
  m["cpu"] = shell_output("grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ *//'");
  m["hardware_threads"] = std::thread::hardware_concurrency();
#ifdef COTREG_HAVE_OPENMP
  m["omp_max_threads"] = omp_get_max_threads();
#endif
  m["load_average"] = shell_output("cut -d' ' -f1-3 /proc/loadavg");
  return m;
}
}  // namespace

void eval_experiment_add_options(CLI::App& app, EvalExperimentArgs* a, EvalTableOptions* o) {
  app.add_option("--data", a->data,
                 "dataset (any layout cotreg eval accepts), or a data root holding 3dmatch/ (default: "
                 "COTREG_DATA_DIR, i.e. its 3dmatch pairs)");
  app.add_option("--model", a->model, "COTReg model file (default: the last models/cotreg-*.bin)");
  app.add_option("--out", a->out, "results folder (default: experiments/results/<name>)");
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
  if (a.out.empty()) a.out = source_dir() + "/experiments/results/" + a.name;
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
  const std::string src = source_dir();
  const std::string commit = shell_output("git -C '" + src + "' rev-parse HEAD 2>/dev/null");
  // Dirty: tracked sources differ from the commit (experiments/results are the runs' own outputs).
  const bool dirty = !shell_output("git -C '" + src +
                                   "' status --porcelain --untracked-files=no -- . ':!experiments/results' 2>/dev/null")
                          .empty();
  char date[64];
  const std::time_t now = std::time(nullptr);
  std::strftime(date, sizeof date, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&now));
  const nlohmann::json facts = {{"experiment", a.name},
                                {"command", command},
                                {"commit", commit},
                                {"dirty", dirty},
                                {"date_utc", date},
                                {"config", config},
                                {"full", a.full},
                                {"seed", o.ransac.seed},
                                {"pairs", r.records.size()},
                                {"wall_s_this_invocation", wall},
                                {"machine", machine_facts()}};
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
