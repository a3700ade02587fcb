# pipeline/: low layer (io, geometry) used by every module, then the classical registration
# pipeline, metrics and the `cotreg` CLI.

# ---- low layer
add_library(cotreg_geometry
  geometry/point_cloud.cc
  geometry/transform.cc
  geometry/subsample.cc
  geometry/neighbors.cc)
target_link_libraries(cotreg_geometry PUBLIC cotreg_common cotreg_flags nanoflann::nanoflann)

add_library(cotreg_io
  io/file_util.cc
  io/ply.cc
  io/pcd.cc
  io/npy.cc
  io/kitti.cc
  io/threedmatch.cc
  io/pairs.cc
  io/cloud_coords.cc
  io/cloud_io.cc
  io/transform_text.cc
  io/datasets.cc
  io/plot_font.cc
  io/plot.cc)
target_link_libraries(cotreg_io PUBLIC cotreg_geometry cotreg_common cotreg_flags)
target_sources(cotreg_geometry PRIVATE geometry/normals.cc)

# ---- high layer: classical registration, metrics
add_library(cotreg_registration
  registration/fpfh.cc
  registration/kabsch.cc
  registration/matching.cc
  registration/ransac.cc
  registration/icp.cc
  registration/lgr.cc
  registration/register.cc)
target_link_libraries(cotreg_registration PUBLIC cotreg_geometry cotreg_common cotreg_flags Ceres::ceres)

add_library(cotreg_metrics metrics/metrics.cc)
target_link_libraries(cotreg_metrics PUBLIC cotreg_geometry cotreg_common cotreg_flags)

# ---- training data (issue 6)
add_subdirectory(train)
add_subdirectory(model)

# ---- the paper's Table 1 / 2 evaluation (cotreg eval --table)
add_library(cotreg_eval eval/eval_table.cc eval/eval_report.cc eval/eval_experiment.cc)
target_link_libraries(cotreg_eval PUBLIC cotreg_model cotreg_metrics cotreg_registration cotreg_io nlohmann_json::nlohmann_json CLI11::CLI11)
target_compile_definitions(cotreg_eval PRIVATE COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}" COTREG_DATA_DIR="${COTREG_DATA_DIR}")  # models/, default data

# ---- the CLI's shared options and per-pair reports (cli/cli_common.cc): the `cotreg`
# executable's and the experiments' (experiments/common), and tested on its own.
add_library(cotreg_cli cli/cli_common.cc)
target_link_libraries(cotreg_cli PUBLIC cotreg_eval cotreg_model cotreg_registration cotreg_metrics cotreg_io cotreg_flags
  CLI11::CLI11 nlohmann_json::nlohmann_json)

# ---- the `cotreg` executable (build/cotreg). Subcommands: cli/cmd_<name>.cc, listed in main.cc.
add_executable(cotreg
  cli/main.cc
  cli/cmd_register.cc
  cli/cmd_eval.cc
  cli/cmd_demo.cc
  cli/cmd_convert.cc
  cli/cmd_ransac.cc
  cli/cmd_train.cc
  cli/cmd_crops.cc
  cli/cmd_retune.cc)
target_link_libraries(cotreg PRIVATE cotreg_cli cotreg_eval cotreg_trainer cotreg_model cotreg_registration cotreg_metrics cotreg_io cotreg_flags
  CLI11::CLI11 nlohmann_json::nlohmann_json)

# ---- benchmarks (make bench)
cotreg_add_bench(pipeline_bench SOURCES bench/pipeline_bench.cc LIBS cotreg_registration cotreg_io)
cotreg_add_bench(lgr_diag SOURCES bench/lgr_diag.cc LIBS cotreg_model cotreg_io)  # LGR diagnostics (docs/benchmarks.md)
cotreg_add_bench(search_bench SOURCES bench/search_bench.cc LIBS cotreg_model cotreg_train_data cotreg_io)  # session 36 (docs/benchmarks.md)
