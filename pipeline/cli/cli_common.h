// Shared pieces of the `cotreg` subcommands. A subcommand lives in its own cmd_<name>.cc and
// exposes `Subcommand cli_add_<name>(CLI::App& root)`; main.cc lists them.
#pragma once

#include <CLI/CLI.hpp>
#include <Eigen/Core>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>

#include "pipeline/eval/eval_table.h"
#include "pipeline/io/cloud_coords.h"
#include "pipeline/io/pairs.h"
#include "pipeline/metrics/metrics.h"
#include "pipeline/model/cotreg.h"
#include "pipeline/model/register_learned.h"
#include "pipeline/registration/register.h"

namespace cotreg {

// Exit codes (docs/cli.md).
constexpr int kExitOk = 0;
constexpr int kExitError = 1;          // bad input, I/O error, ...
constexpr int kExitUsage = 2;          // bad command line
constexpr int kExitNotRegistered = 3;  // the estimator produced no pose

// Parses the command line into `app`, as every cotreg executable does (cotreg, the experiments):
// nullopt when it parsed (run on), else the exit code to return: 0 after --help (printed to
// `out`), kExitUsage after a parse error (CLI11's message on `err`). An app with subcommands
// refuses a first argument that is neither an option nor one of them, naming it and the
// subcommands (CLI11 says only "A subcommand is required").
std::optional<int> cli_parse(CLI::App& app, int argc, const char* const* argv,
                             std::ostream& out = std::cout, std::ostream& err = std::cerr);

struct Subcommand {
  CLI::App* app = nullptr;
  // Runs the parsed subcommand; `command_line` is the whole invocation, shell-quoted
  // (io_command_line(argc, argv)), for outputs that record how they were made.
  std::function<int(const std::string& command_line)> run;
};

// The registration options every subcommand that registers exposes (--voxel, --estimator, ...).
struct RegisterCli {
  RegisterOptions opts;
  std::string features = "fpfh";
  std::string estimator = "ransac";
  std::string refine = "none";
  int threads = 0;
  // Learned path (--model FILE, or --features cotreg): the trained COTReg network.
  std::string model_path;
  std::string ot_override;  // --ot-override JSON: the loaded model's coarse_ot / fine_ot changed at inference
  int num_samples = 0;           // --samples: top-n correspondences by confidence, 0 = all
  double corr_distance = 0.05;   // --corr-distance: RANSAC inlier distance on learned matches (peers: 5 cm)
  // eval --table sets this before finalize(): its RANSAC runs at --corr-distance on every row,
  // the FPFH rows' too, so the flag is accepted without --model (elsewhere the FPFH path's RANSAC
  // distance is ransac_distance_factor x --voxel and the flag is refused without --model).
  bool corr_distance_for_fpfh = false;
  double data_voxel = 0;  // --data-voxel: learned path, the data's voxel the model's first voxel
                          // sees (0 = as given)
  // Both clouds are multiplied by this before registration; the pose and the matches are mapped
  // back (cli_register_entry). finalize() sets it to first_voxel / data_voxel on the learned path
  // (1 otherwise) and scales the learned distances with it; a caller that sets it after finalize()
  // (the experiments' FPFH rows) scales its own distances.
  double scale = 1;
  double lgr_radius = 0.1;       // --lgr-radius: LGR acceptance radius on learned matches (GeoTransformer: 10 cm)
  std::string lgr_local = "fit";  // --lgr-local: fit (one fit per patch pair, GeoTransformer) or triplets
  std::string matcher = "cot";   // --matcher: cot (coupled OT, the paper) or mnn (mutual NN on the same features)
  std::string fine_extraction = "union";  // --fine-extraction: union (row U column argmax) or mutual
  std::string fine_confidence = "patch-max";  // --fine-confidence: patch-max or dual
  int max_coarse = 0;                         // --max-coarse: keep the K most confident coarse matches (0 = all)
  // --rotation-search: none, t12, o24, i60, plane (pipeline/model/rotation_search.h); empty = the
  // model's stored setting (CotregConfig::rotation_search), resolved by finalize().
  std::string rotation_search;
  bool rotation_search_from_model = false;    // finalize() took it from the model file
  int rotation_selection = 1000;              // --rotation-selection: top-n the selection RANSAC sees
  double rotation_spin = 30;                  // --rotation-spin: spin step (deg) of --rotation-search plane
  std::shared_ptr<const CotregModel> model;  // loaded by finalize()
  LearnedRegisterOptions learned;
  // The learned-path options add_to() declared: finalize() refuses them, when given, on the
  // FPFH path (no --model), which would otherwise ignore them without a word.
  std::vector<const CLI::Option*> learned_only;
  // The FPFH matcher's options: a command that runs no FPFH row beside the model (register, eval
  // without --table) calls refuse_fpfh_only() after finalize(); demo and eval --table use them.
  std::vector<const CLI::Option*> fpfh_only;
  const CLI::Option* features_option = nullptr;  // finalize() refuses --features fpfh with --model
  const CLI::Option* model_option = nullptr;
  const CLI::Option* corr_distance_option = nullptr;  // learned path, or eval --table's every row
  void add_to(CLI::App* app);
  void finalize();  // maps the strings into opts and validates, loads the model; throws cotreg::Error
  void refuse_fpfh_only() const;  // throws cotreg::Error naming an FPFH option given with --model
};

// The FPFH row a command runs beside the learned one (demo): reg.opts, with RANSAC for lgr, which
// needs the learned path's patch groups (FPFH matches have none); the other estimators as given.
RegisterOptions cli_fpfh_row_options(const RegisterCli& reg);

// `cotreg eval --table`'s own flags (the rest are RegisterCli's).
struct TableArgs {
  bool table = false, fresh = false, no_fpfh = false;
  std::vector<int> samples = {5000, 2500, 1000, 500, 250};
  std::vector<std::string> matchers = {"cot", "mnn"};
  std::vector<std::string> estimators = {"ransac", "svd"};
  double coarse_radius = 0;
};
// The table's options from a finalized RegisterCli and the table flags: the learned rows' RANSAC
// at --corr-distance, the FPFH rows' settings from --voxel, the learned-path switches; no
// learned rows without a model. Validated; --refine icp is refused (the tables have none).
EvalTableOptions eval_table_options_of(const RegisterCli& reg, const TableArgs& t);

// One registered pair with its metrics (when the pair has ground truth).
struct PairReport {
  std::string source, target, scene;
  int source_id = -1, target_id = -1;
  bool ok = false;
  std::string status, error;  // error: message of a failure to read/process
  Eigen::Matrix4d T = Eigen::Matrix4d::Identity();  // in the files' frames
  bool has_gt = false;
  PairMetrics metrics;  // in the clouds' local frames (about the origins below)
  RegisterResult reg;  // on the clouds about their origins, times `scale` (reg.T is in those units)
  double scale = 1;    // RegisterCli::scale: reg's clouds are (file point - origin) x scale
  // Non-zero for a cloud far from its file's origin (cloud_read_local): reg's clouds are
  // file point - origin, and T = transform_from_local(reg.T, origin_src, origin_tgt).
  Eigen::Vector3d origin_src = Eigen::Vector3d::Zero(), origin_tgt = Eigen::Vector3d::Zero();
  bool recentred() const { return !origin_src.isZero(0) || !origin_tgt.isZero(0); }
};

// Reads both clouds (cloud_read_local: a cloud far from its file's origin is re-centred),
// registers, evaluates against e.T when e.has_gt. `info` may be null.
PairReport cli_register_entry(const PairEntry& e, const RegisterOptions& opts, const Eigen::Matrix<double, 6, 6>* info);
// The same with the command line's choice of path: the learned model when one is loaded, on the
// clouds times cli.scale (--data-voxel).
PairReport cli_register_entry(const PairEntry& e, const RegisterCli& cli, const Eigen::Matrix<double, 6, 6>* info);
// The same on clouds already read (each about its origin, zero for a file-frame cloud): T_gt
// (files' frames) may be null; the report's names are left empty.
PairReport cli_register_clouds(const LocalCloud& src, const LocalCloud& tgt, const RegisterCli& cli,
                               const Eigen::Matrix4d* T_gt,
                               const Eigen::Matrix<double, 6, 6>* info);
nlohmann::json cli_report_json(const PairReport& r);
// Writes the putative matches as a K x 6 .npy [src xyz | tgt xyz] in the files' frames: float32
// (the peer's format), or float64 when a cloud was re-centred (float32 would coarsen it).
void cli_save_correspondences(const std::string& path, const PairReport& r);
// A K x 6 match file [src xyz | tgt xyz] as two clouds, each about its own origin: zero, or its
// centre when it is far from the file's origin (cloud_coords_local; a float64 file of
// georeferenced matches, as cli_save_correspondences writes for re-centred clouds).
struct MatchFile {
  LocalCloud src, tgt;  // (K, 3) each, row k is match k
};
MatchFile cli_read_matches(const std::string& path);  // throws cotreg::Error naming the file
// Human summary of one pair (pose, timings, errors).
void cli_print_report(const PairReport& r, std::ostream& os);

// Progress bar on stderr: "[=====>     ] 3/10 label".
void cli_progress(int done, int total, const std::string& label);

}  // namespace cotreg
