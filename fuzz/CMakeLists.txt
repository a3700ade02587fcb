# libFuzzer targets, one per parser (COTREG_FUZZ=ON; needs clang):
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DCOTREG_FUZZ=ON -DCOTREG_BUILD_TESTS=OFF -DCOTREG_BUILD_BENCH=OFF
#   cmake --build build-fuzz --target fuzz_ply && build-fuzz/fuzz_ply fuzz/corpus/ply -max_total_time=60
# The parsers' sources are compiled into each target so that they are instrumented too.
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "COTREG_FUZZ needs clang (-DCMAKE_CXX_COMPILER=clang++)")
endif()
set(COTREG_FUZZ_PARSER_SOURCES
  ${CMAKE_SOURCE_DIR}/pipeline/io/file_util.cc
  ${CMAKE_SOURCE_DIR}/pipeline/io/ply.cc
  ${CMAKE_SOURCE_DIR}/pipeline/io/pcd.cc
  ${CMAKE_SOURCE_DIR}/pipeline/io/npy.cc
  ${CMAKE_SOURCE_DIR}/pipeline/io/kitti.cc
  ${CMAKE_SOURCE_DIR}/pipeline/io/threedmatch.cc
  ${CMAKE_SOURCE_DIR}/pipeline/io/pairs.cc
  ${CMAKE_SOURCE_DIR}/pipeline/io/transform_text.cc
  ${CMAKE_SOURCE_DIR}/pipeline/geometry/point_cloud.cc)
# The parsers, instrumented once (fuzzer coverage + ASan + UBSan), shared by every target.
add_library(cotreg_fuzz_parsers OBJECT ${COTREG_FUZZ_PARSER_SOURCES})
target_include_directories(cotreg_fuzz_parsers PUBLIC ${CMAKE_SOURCE_DIR})
target_compile_options(cotreg_fuzz_parsers PUBLIC -g -O1 -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined)
target_link_libraries(cotreg_fuzz_parsers PUBLIC Eigen3::Eigen)
foreach(t ply pcd npy kitti gt_log gt_info gt_overlap pairs transform)
  add_executable(fuzz_${t} fuzz_${t}.cc)
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
  target_link_libraries(fuzz_${t} PRIVATE cotreg_fuzz_parsers)
endforeach()
