cmake_minimum_required(VERSION 3.25)
# C is enabled only for Debian 12's VTK 9.1 package (pulled in by pcl_io): its exported VTK::mpi
# names MPI::MPI_C, which FindMPI defines only when C is enabled; without it generation fails with
# "The link interface of target VTK::mpi contains: MPI::MPI_C but the target was not found".
project(pcl_pbmh VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Point-Based Manifold Harmonics for the Point Cloud Library")

# Conventions (so adding a unit never needs an edit here):
#   src/*.cpp            -> compiled into the library target pcl_pbmh
#   tools/pcl_pbmh_*.cpp -> one executable per file, same name
#   test/test_*.cpp      -> one GoogleTest executable per file, registered with ctest
#   bench/bench_*.cpp    -> one benchmark executable per file (never run by ctest)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

option(PCL_PBMH_BUILD_TESTS "Build the test suite" ON)
option(PCL_PBMH_BUILD_TOOLS "Build the command-line tools" ON)
option(PCL_PBMH_BUILD_BENCHMARKS "Build the benchmark programs" ON)
option(PCL_PBMH_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
# A shared library by default: consumers then never see the private CHOLMOD link. A static
# build (-DBUILD_SHARED_LIBS=OFF) also works; its exported link line then names CHOLMOD and
# suitesparseconfig by absolute path (the Debian location), see cmake/pcl_pbmhConfig.cmake.in.
option(BUILD_SHARED_LIBS "Build pcl_pbmh as a shared library" ON)

# No -march here on purpose: Eigen code compiled with other SIMD flags than PCL's own build
# breaks alignment assumptions across the library boundary (see docs/GUIDE notes).
if(PCL_PBMH_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_link_options(-fsanitize=address,undefined)
endif()

find_package(PCL 1.13 REQUIRED COMPONENTS common io search kdtree features)
find_package(PCL 1.13 QUIET COMPONENTS visualization)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Spectra 1.0 REQUIRED CONFIG)
find_package(OpenMP REQUIRED COMPONENTS CXX)
find_package(Boost REQUIRED)

# CHOLMOD (SuiteSparse, Debian libsuitesparse-dev): supernodal sparse Cholesky for the
# shift-invert eigen solver; measured much faster than Eigen's simplicial LDLT (docs/BENCHMARKS.md).
find_path(CHOLMOD_INCLUDE_DIR cholmod.h PATH_SUFFIXES suitesparse REQUIRED)
find_library(CHOLMOD_LIBRARY cholmod REQUIRED)
find_library(SUITESPARSE_CONFIG_LIBRARY suitesparseconfig REQUIRED)
# BLAS (libblas.so from libblas-dev or OpenBLAS, which libsuitesparse-dev depends on): dgemm for
# the LOBPCG's dense block products (src/blas_block_products.h).
find_library(BLAS_LIBRARY blas REQUIRED)

set(PCL_PBMH_PCL_LIBS pcl_common pcl_io pcl_search pcl_kdtree pcl_features)
# FLANN 1.9 (Debian) headers call LZ4, but PCL's FLANN::FLANN target does not link it (flann.pc
# does list liblz4). Code that instantiates pcl::KdTreeFLANN itself, i.e. any use of the
# templates with a custom point type and PCL_NO_PRECOMPILE, otherwise fails to link with
# "undefined reference to LZ4_decompress_safe_continue". Public, so consumers get it too.
find_library(PCL_PBMH_LZ4_LIBRARY lz4 REQUIRED)

# Install layout. Needed before the targets: CMAKE_INSTALL_INCLUDEDIR is expanded into the
# INSTALL_INTERFACE include directory below. Installed tools find the installed library
# through a relative RPATH, so an install to any prefix runs without LD_LIBRARY_PATH.
include(GNUInstallDirs)
set(CMAKE_INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")

file(GLOB PCL_PBMH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(pcl_pbmh ${PCL_PBMH_SOURCES})
add_library(pcl_pbmh::pcl_pbmh ALIAS pcl_pbmh)
target_include_directories(pcl_pbmh PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_include_directories(pcl_pbmh SYSTEM PUBLIC ${PCL_INCLUDE_DIRS})
target_include_directories(pcl_pbmh SYSTEM PRIVATE ${CHOLMOD_INCLUDE_DIR})
target_compile_definitions(pcl_pbmh PUBLIC ${PCL_DEFINITIONS})
target_link_libraries(pcl_pbmh
  PUBLIC ${PCL_PBMH_PCL_LIBS} Eigen3::Eigen Spectra::Spectra OpenMP::OpenMP_CXX ${PCL_PBMH_LZ4_LIBRARY}
  PRIVATE ${CHOLMOD_LIBRARY} ${SUITESPARSE_CONFIG_LIBRARY} ${BLAS_LIBRARY})
target_compile_options(pcl_pbmh PRIVATE -Wall -Wextra)
# The heat-kernel pair kernel: no fused multiply-adds, so its clones for every x86-64 level give
# the same bits (the kernel's part of S is the same on every CPU, and bitwise symmetric); no errno
# from sqrt, so the square root vectorises; no trapping floating-point compares (nothing here
# enables FP traps), without which GCC 12 left the weights loop scalar in the x86-64-v3 and
# baseline clones ("control flow in loop" at the exp's argument clamp). None of the three changes
# a result bit (the same hash of the kernel's outputs with and without; src/heat_kernel_pair_kernel.h).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/heat_kernel_pair_kernel.cpp
  PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno;-fno-trapping-math")
# The public headers are C++17: consumers of the installed package get it through the target.
target_compile_features(pcl_pbmh PUBLIC cxx_std_17)
set_target_properties(pcl_pbmh PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})

if(PCL_PBMH_BUILD_TOOLS)
  file(GLOB PCL_PBMH_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tools/pcl_pbmh_*.cpp)
  foreach(tool_source ${PCL_PBMH_TOOL_SOURCES})
    get_filename_component(tool_name ${tool_source} NAME_WE)
    if(tool_name STREQUAL "pcl_pbmh_render" AND NOT PCL_VISUALIZATION_FOUND)
      message(WARNING "PCL visualization not found: ${tool_name} is not built")
      continue()
    endif()
    add_executable(${tool_name} ${tool_source})
    target_link_libraries(${tool_name} PRIVATE pcl_pbmh)
    if(tool_name STREQUAL "pcl_pbmh_render")
      target_link_libraries(${tool_name} PRIVATE pcl_visualization)
    endif()
    target_compile_options(${tool_name} PRIVATE -Wall -Wextra)
    install(TARGETS ${tool_name} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
  endforeach()
endif()

if(PCL_PBMH_BUILD_BENCHMARKS)
  file(GLOB PCL_PBMH_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/bench_*.cpp)
  foreach(bench_source ${PCL_PBMH_BENCH_SOURCES})
    get_filename_component(bench_name ${bench_source} NAME_WE)
    add_executable(${bench_name} ${bench_source})
    target_link_libraries(${bench_name} PRIVATE pcl_pbmh)
    target_compile_options(${bench_name} PRIVATE -Wall -Wextra)
  endforeach()
endif()

# ---- install / export: find_package(pcl_pbmh) + target_link_libraries(x pcl_pbmh::pcl_pbmh) ----
include(CMakePackageConfigHelpers)
set(PCL_PBMH_INSTALL_CMAKEDIR ${CMAKE_INSTALL_LIBDIR}/cmake/pcl_pbmh)
set_target_properties(pcl_pbmh PROPERTIES EXPORT_NAME pcl_pbmh)
install(TARGETS pcl_pbmh EXPORT pcl_pbmhTargets
  LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
  ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
  RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# Headers including impl/*.hpp, so custom point types work with PCL_NO_PRECOMPILE.
install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/pcl_pbmh
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}
  FILES_MATCHING PATTERN "*.h" PATTERN "*.hpp")
install(EXPORT pcl_pbmhTargets
  NAMESPACE pcl_pbmh::
  FILE pcl_pbmhTargets.cmake
  DESTINATION ${PCL_PBMH_INSTALL_CMAKEDIR})
configure_package_config_file(
  ${CMAKE_CURRENT_SOURCE_DIR}/cmake/pcl_pbmhConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/pcl_pbmhConfig.cmake
  INSTALL_DESTINATION ${PCL_PBMH_INSTALL_CMAKEDIR}
  PATH_VARS CMAKE_INSTALL_INCLUDEDIR CMAKE_INSTALL_BINDIR)
write_basic_package_version_file(
  ${CMAKE_CURRENT_BINARY_DIR}/pcl_pbmhConfigVersion.cmake
  VERSION ${PROJECT_VERSION}
  COMPATIBILITY SameMajorVersion)
install(FILES
  ${CMAKE_CURRENT_BINARY_DIR}/pcl_pbmhConfig.cmake
  ${CMAKE_CURRENT_BINARY_DIR}/pcl_pbmhConfigVersion.cmake
  DESTINATION ${PCL_PBMH_INSTALL_CMAKEDIR})
install(FILES ${CMAKE_CURRENT_SOURCE_DIR}/package.xml
  DESTINATION ${CMAKE_INSTALL_DATADIR}/pcl_pbmh)

if(PCL_PBMH_BUILD_TESTS)
  enable_testing()
  add_subdirectory(test)
endif()

# A subset of the targets as one target, for scripts/sanitize.sh --ci: `cmake --build --target a b`
# builds a, then b (CMake's top-level Makefile is .NOTPARALLEL, so one job per test executable),
# while the dependencies of a single target build in parallel.
set(PCL_PBMH_SUBSET_TARGETS "" CACHE STRING
    "Targets built by the target pcl_pbmh_subset (empty: no such target)")
if(PCL_PBMH_SUBSET_TARGETS)
  add_custom_target(pcl_pbmh_subset)
  add_dependencies(pcl_pbmh_subset ${PCL_PBMH_SUBSET_TARGETS})
endif()
