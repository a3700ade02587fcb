cmake_minimum_required(VERSION 3.20)
project(cotreg VERSION 0.1.0 LANGUAGES CXX)

# ---------------------------------------------------------------- options
option(COTREG_NATIVE "Compile with -march=native (off for portable binaries)" ON)
option(COTREG_OPENMP "Use OpenMP" ON)
option(COTREG_OPENBLAS "Use OpenBLAS for large GEMMs (else Eigen's own GEMM)" ON)
option(COTREG_BUILD_TESTS "Build the GoogleTest suite" ON)
option(COTREG_BUILD_BENCH "Build Google Benchmark targets" ON)
option(COTREG_FUZZ "Build libFuzzer targets (needs clang; -fsanitize=fuzzer,address,undefined)" OFF)
set(COTREG_SANITIZE "" CACHE STRING
    "Instrument every cotreg target and test with these sanitizers, e.g. address,undefined (make sanitize)")
set(COTREG_DATA_DIR "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Real scans (../shared/data)")
set(COTREG_SHARED_DIR "${COTREG_DATA_DIR}/.." CACHE PATH "The shared/ folder (docs, peers, data)")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")
set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g -DNDEBUG")
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})

# ---------------------------------------------------------------- dependencies (Debian 12 versions)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nanoflann 1.4 REQUIRED)
find_package(cereal 1.3 REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(nlohmann_json 3.11 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(Threads REQUIRED)
if(COTREG_OPENMP)
  find_package(OpenMP REQUIRED)
endif()
if(COTREG_OPENBLAS)
  find_library(OPENBLAS_LIB NAMES openblas PATHS /usr/lib/x86_64-linux-gnu/openblas-pthread REQUIRED)
  find_path(OPENBLAS_INCLUDE cblas.h PATHS /usr/include/x86_64-linux-gnu/openblas-pthread NO_DEFAULT_PATH REQUIRED)
endif()
find_path(STB_INCLUDE stb_image_write.h PATHS /usr/include/stb REQUIRED)

# Common compile settings every cotreg target links against.
add_library(cotreg_flags INTERFACE)
target_include_directories(cotreg_flags INTERFACE ${CMAKE_SOURCE_DIR})
target_compile_options(cotreg_flags INTERFACE -Wall -Wextra -Wno-unused-parameter)
# GCC 12.0-12.2 reports false (maybe-)uninitialized values inside its own AVX-512 intrinsics that
# take _mm512_undefined_pd() (Eigen's horizontal sums, max and vector log, reached from ot/,
# experiments/ and tests; GCC bug 105593); opencv PR 22512 silences the same false positive.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 12.3)
  target_compile_options(cotreg_flags INTERFACE -Wno-maybe-uninitialized -Wno-uninitialized)
endif()
if(COTREG_NATIVE)
  target_compile_options(cotreg_flags INTERFACE -march=native)
  # Debian's Ceres (libceres.a, the target its CMake config exports) is built for baseline x86-64,
  # where Eigen assumes at most 16-byte alignment. Its copies of Eigen's inline templates
  # (aligned_malloc, kernels) are link-once symbols that can win over ours at link time; with
  # AVX-512 our copies assume 64-byte alignment, and memory from Ceres' allocator then crashed an
  # aligned load in the OT backward (docs/decisions.md, "Build and errors"). Capping Eigen's
  # alignment at 16 bytes makes both copies agree; unaligned vector loads cost nothing measurable here.
  target_compile_definitions(cotreg_flags INTERFACE EIGEN_MAX_ALIGN_BYTES=16 EIGEN_MAX_STATIC_ALIGN_BYTES=16)
endif()
target_link_libraries(cotreg_flags INTERFACE Eigen3::Eigen Threads::Threads)
if(COTREG_SANITIZE)
  # Debian's libraries (Ceres, OpenBLAS, libgomp) stay uninstrumented; ASan and UBSan tolerate that.
  # -fno-sanitize-recover turns every UBSan report into a failing test.
  target_compile_options(cotreg_flags INTERFACE -fsanitize=${COTREG_SANITIZE} -fno-sanitize-recover=all
                         -fno-omit-frame-pointer -g)
  target_link_options(cotreg_flags INTERFACE -fsanitize=${COTREG_SANITIZE})
endif()
if(COTREG_OPENMP)
  target_link_libraries(cotreg_flags INTERFACE OpenMP::OpenMP_CXX)
  target_compile_definitions(cotreg_flags INTERFACE COTREG_HAVE_OPENMP=1)
else()
  # Without OpenMP every `#pragma omp` is a serial loop by design; do not warn about each one.
  target_compile_options(cotreg_flags INTERFACE -Wno-unknown-pragmas)
endif()
if(COTREG_OPENBLAS)
  add_library(cotreg_blas INTERFACE)
  target_include_directories(cotreg_blas INTERFACE ${OPENBLAS_INCLUDE})
  target_link_libraries(cotreg_blas INTERFACE ${OPENBLAS_LIB})
  target_compile_definitions(cotreg_blas INTERFACE COTREG_HAVE_OPENBLAS=1)
else()
  add_library(cotreg_blas INTERFACE)
endif()

# ---------------------------------------------------------------- tests helper
if(COTREG_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
# cotreg_add_tests(<suite> SOURCES a_test.cc ... LIBS lib ...): one gtest binary per module.
function(cotreg_add_tests suite)
  if(NOT COTREG_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${suite} ${T_SOURCES})
  target_link_libraries(${suite} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main cotreg_flags)
  target_compile_definitions(${suite} PRIVATE
    COTREG_DATA_DIR="${COTREG_DATA_DIR}"
    COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    COTREG_SHARED_DIR="${COTREG_SHARED_DIR}")
  # 2 ctest jobs x 1 OpenMP thread on 2 cores; passive waiting so a descheduled thread does not
  # stall every parallel region (20x slowdowns seen on a loaded machine). Tests that compare thread
  # counts set them explicitly.
  gtest_discover_tests(${suite} DISCOVERY_TIMEOUT 120 PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=1;OMP_WAIT_POLICY=PASSIVE")
endfunction()

# ---------------------------------------------------------------- benchmarks helper
if(COTREG_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_custom_target(benchmarks)
endif()
# cotreg_add_bench(<name> SOURCES ... LIBS ...): built by `make bench` only.
function(cotreg_add_bench name)
  if(NOT COTREG_BUILD_BENCH)
    return()
  endif()
  cmake_parse_arguments(B "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} EXCLUDE_FROM_ALL ${B_SOURCES})
  target_link_libraries(${name} PRIVATE ${B_LIBS} benchmark::benchmark cotreg_flags)
  target_compile_definitions(${name} PRIVATE COTREG_DATA_DIR="${COTREG_DATA_DIR}"
    COTREG_SOURCE_DIR="${CMAKE_SOURCE_DIR}" COTREG_SHARED_DIR="${COTREG_SHARED_DIR}")
  add_dependencies(benchmarks ${name})
endfunction()

# ---------------------------------------------------------------- modules, lowest layer first
add_subdirectory(common)
add_subdirectory(pipeline)     # io + geometry (low layer) and registration/metrics/CLI (high layer)
add_subdirectory(autograd)
add_subdirectory(nn)
add_subdirectory(kpconv)
add_subdirectory(ot)
add_subdirectory(experiments)
if(COTREG_BUILD_TESTS)
  add_subdirectory(tests)
endif()

if(COTREG_FUZZ)
  add_subdirectory(fuzz)
endif()
