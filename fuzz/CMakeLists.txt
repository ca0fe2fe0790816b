# libFuzzer build of the PCD -> harmonics path (issue 8). A separate project on purpose: it needs
# clang (-fsanitize=fuzzer) while the main build uses the default compiler, and it compiles the
# library sources itself so that they are instrumented for coverage and sanitizers.
#
#   cmake -S fuzz -B build-fuzz -DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++
#   cmake --build build-fuzz -j2
#   build-fuzz/fuzz_pcd_harmonics -max_total_time=60 corpus_dir
# or simply scripts/fuzz.sh (see fuzz/README.md).
cmake_minimum_required(VERSION 3.25)
# C: Debian 12's VTK (pulled in by pcl_io) needs MPI::MPI_C, see the main CMakeLists.txt.
project(pcl_pbmh_fuzz LANGUAGES C CXX)

if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (libFuzzer): configure with "
                      "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++")
endif()
if(NOT CMAKE_BUILD_TYPE)
  # Optimised (the pipeline does real numerics) but with line tables for readable crash stacks.
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)

get_filename_component(PCL_PBMH_ROOT ${CMAKE_CURRENT_SOURCE_DIR}/.. ABSOLUTE)

find_package(PCL 1.13 REQUIRED COMPONENTS common io search kdtree features)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Spectra 1.0 REQUIRED CONFIG)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSE_CONFIG_LIBRARY suitesparseconfig REQUIRED)
find_library(BLAS_LIBRARY blas REQUIRED) # dgemm of the LOBPCG (src/blas_block_products.h)
find_library(PCL_PBMH_LZ4_LIBRARY lz4 REQUIRED)

# Every sanitizer error is fatal (no recovery): a finding must stop the run and leave an artifact.
set(PCL_PBMH_FUZZ_SANITIZERS -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)

# The library, instrumented for coverage (fuzzer-no-link) and sanitizers. Static, so the fuzz
# binary is self-contained.
file(GLOB PCL_PBMH_SOURCES CONFIGURE_DEPENDS ${PCL_PBMH_ROOT}/src/*.cpp)
# Not on the PCD -> harmonics path (filters, salient points, colour maps): not compiled here.
list(FILTER PCL_PBMH_SOURCES EXCLUDE REGEX "/(colormap|salient_points|spectral_transform)\\.cpp$")
add_library(pcl_pbmh_fuzzlib STATIC ${PCL_PBMH_SOURCES})
target_include_directories(pcl_pbmh_fuzzlib PUBLIC ${PCL_PBMH_ROOT}/include)
target_include_directories(pcl_pbmh_fuzzlib SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_include_directories(pcl_pbmh_fuzzlib SYSTEM PRIVATE ${CHOLMOD_INCLUDE_DIR})
target_compile_definitions(pcl_pbmh_fuzzlib PUBLIC ${PCL_DEFINITIONS})
target_compile_options(pcl_pbmh_fuzzlib PUBLIC ${PCL_PBMH_FUZZ_SANITIZERS} -fsanitize=fuzzer-no-link)
target_link_libraries(pcl_pbmh_fuzzlib
  PUBLIC pcl_common pcl_io pcl_search pcl_kdtree pcl_features Eigen3::Eigen Spectra::Spectra OpenMP::OpenMP_CXX
         ${PCL_PBMH_LZ4_LIBRARY} ${CHOLMOD_LIBRARY} ${SUITESPARSE_CONFIG_LIBRARY} ${BLAS_LIBRARY})

# The fuzz target (libFuzzer's main).
add_executable(fuzz_pcd_harmonics fuzz_pcd_harmonics.cpp)
target_link_libraries(fuzz_pcd_harmonics PRIVATE pcl_pbmh_fuzzlib)
target_link_options(fuzz_pcd_harmonics PRIVATE ${PCL_PBMH_FUZZ_SANITIZERS} -fsanitize=fuzzer)

# The same entry point with a plain main() that runs given files once (no libFuzzer engine):
# reproduces a crash artifact under the same sanitizers, and replays the seed corpus.
add_executable(fuzz_pcd_harmonics_replay fuzz_pcd_harmonics.cpp replay_main.cpp)
target_link_libraries(fuzz_pcd_harmonics_replay PRIVATE pcl_pbmh_fuzzlib)
target_link_options(fuzz_pcd_harmonics_replay PRIVATE ${PCL_PBMH_FUZZ_SANITIZERS})

# Writes the seed corpus (fuzz/corpus/*) deterministically from code: the committed seeds can be
# regenerated and reviewed.
add_executable(fuzz_make_corpus make_corpus.cpp)
target_link_libraries(fuzz_make_corpus PRIVATE pcl_pbmh_fuzzlib)
target_link_options(fuzz_make_corpus PRIVATE ${PCL_PBMH_FUZZ_SANITIZERS})

# The reliability tests (test/test_reliability.cpp: bad input, degenerate geometry, memory guard)
# on the same instrumented library: the sanitizer test subset that CI runs (`scripts/fuzz.sh
# --tests`), at the cost of one more executable instead of a second instrumented build. The full
# suite under ASan + UBSan is scripts/sanitize.sh (docs/RELIABILITY.md). The sources the fuzz
# target does not need are compiled into this executable only.
find_package(GTest REQUIRED)
set(PCL_PBMH_OFF_PATH_SOURCES ${PCL_PBMH_ROOT}/src/colormap.cpp ${PCL_PBMH_ROOT}/src/salient_points.cpp
                              ${PCL_PBMH_ROOT}/src/spectral_transform.cpp)
add_executable(sanitized_reliability ${PCL_PBMH_ROOT}/test/test_reliability.cpp ${PCL_PBMH_OFF_PATH_SOURCES})
target_include_directories(sanitized_reliability PRIVATE ${PCL_PBMH_ROOT}/test)
target_link_libraries(sanitized_reliability PRIVATE pcl_pbmh_fuzzlib GTest::gtest GTest::gtest_main)
target_link_options(sanitized_reliability PRIVATE ${PCL_PBMH_FUZZ_SANITIZERS})
