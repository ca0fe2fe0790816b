# ctest script for package.downstream_find_package: install the current build into a fresh
# prefix inside the build directory, then configure, build and run the consumer project
# test/downstream/ against that prefix. Any failing step fails the test.
#
#   cmake -DBUILD_DIR=<build> -DSOURCE_DIR=<repo> -DWORK_DIR=<scratch> -DGENERATOR=<gen>
#         -DCXX_COMPILER=<c++> -DCONFIG=<config> -P run_downstream_test.cmake
cmake_minimum_required(VERSION 3.25)

foreach(var BUILD_DIR SOURCE_DIR WORK_DIR GENERATOR CXX_COMPILER)
  if(NOT DEFINED ${var} OR "${${var}}" STREQUAL "")
    message(FATAL_ERROR "run_downstream_test.cmake: -D${var}=... is required")
  endif()
endforeach()
if(NOT CONFIG)
  set(CONFIG Release)
endif()

function(run_step name)
  message(STATUS "[downstream] ${name}: ${ARGN}")
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE out)
  message("${out}")
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "[downstream] ${name} failed (exit ${rc})")
  endif()
endfunction()

set(prefix "${WORK_DIR}/prefix")
set(consumer_build "${WORK_DIR}/consumer-build")
file(REMOVE_RECURSE "${WORK_DIR}")
file(MAKE_DIRECTORY "${WORK_DIR}")

# 1. Install exactly what `cmake --install` gives a user.
run_step(install "${CMAKE_COMMAND}" --install "${BUILD_DIR}" --prefix "${prefix}" --config "${CONFIG}")

file(GLOB_RECURSE config_files "${prefix}/*/pcl_pbmhConfig.cmake")
file(GLOB_RECURSE version_files "${prefix}/*/pcl_pbmhConfigVersion.cmake")
file(GLOB_RECURSE target_files "${prefix}/*/pcl_pbmhTargets.cmake")
file(GLOB_RECURSE libraries "${prefix}/*/libpcl_pbmh.so" "${prefix}/*/libpcl_pbmh.a")
foreach(kind config_files version_files target_files libraries)
  list(LENGTH ${kind} count)
  if(NOT count EQUAL 1)
    message(FATAL_ERROR "[downstream] expected one installed ${kind}, found ${count}: ${${kind}}")
  endif()
endforeach()
foreach(f include/pcl_pbmh/point_types.h include/pcl_pbmh/radius_graph.h
          include/pcl_pbmh/laplace_operator.h share/pcl_pbmh/package.xml)
  if(NOT EXISTS "${prefix}/${f}")
    message(FATAL_ERROR "[downstream] ${f} was not installed")
  endif()
endforeach()
# Every public header of the source tree, impl/*.hpp included, must be installed.
file(GLOB_RECURSE src_headers RELATIVE "${SOURCE_DIR}/include"
     "${SOURCE_DIR}/include/pcl_pbmh/*.h" "${SOURCE_DIR}/include/pcl_pbmh/*.hpp")
foreach(h ${src_headers})
  if(NOT EXISTS "${prefix}/include/${h}")
    message(FATAL_ERROR "[downstream] header ${h} was not installed")
  endif()
endforeach()
# Installed tools must find the installed library by themselves (relative RPATH).
file(GLOB tools "${prefix}/bin/pcl_pbmh_*")
foreach(tool ${tools})
  execute_process(COMMAND ldd "${tool}" OUTPUT_VARIABLE deps RESULT_VARIABLE rc)
  if(NOT rc EQUAL 0 OR deps MATCHES "not found")
    message(FATAL_ERROR "[downstream] installed ${tool} has unresolved libraries:\n${deps}")
  endif()
endforeach()
list(LENGTH tools n_tools)
list(LENGTH src_headers n_headers)
message(STATUS "[downstream] installed: ${libraries}, ${n_headers} headers, ${n_tools} tools")

# 2. Configure the consumer with nothing but the prefix (no package registry, no build tree).
run_step(configure "${CMAKE_COMMAND}" -S "${SOURCE_DIR}/test/downstream" -B "${consumer_build}"
         -G "${GENERATOR}"
         "-DCMAKE_CXX_COMPILER=${CXX_COMPILER}"
         "-DCMAKE_BUILD_TYPE=${CONFIG}"
         "-DCMAKE_PREFIX_PATH=${prefix}"
         -DCMAKE_FIND_USE_PACKAGE_REGISTRY=OFF
         "-DPCL_PBMH_TEST_EXPECTED_PREFIX=${prefix}"
         "-DPCL_PBMH_TEST_SOURCE_DIR=${SOURCE_DIR}")

# 3. Build it (compile and link against the installed library).
run_step(build "${CMAKE_COMMAND}" --build "${consumer_build}" --config "${CONFIG}")

# 4. Run it: it checks exact results of the public API and exits non-zero on any mismatch.
find_program(consumer pcl_pbmh_consumer PATHS "${consumer_build}" "${consumer_build}/${CONFIG}"
             NO_DEFAULT_PATH REQUIRED)
run_step(run "${consumer}" "${WORK_DIR}/consumer_areas.pcd")
