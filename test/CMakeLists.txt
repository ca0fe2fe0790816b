find_package(GTest REQUIRED)
include(GoogleTest)

# Shared synthetic-cloud helpers for the tests live in test/support/ (header-only).
file(GLOB PCL_PBMH_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(test_source ${PCL_PBMH_TEST_SOURCES})
  get_filename_component(test_name ${test_source} NAME_WE)
  add_executable(${test_name} ${test_source})
  target_link_libraries(${test_name} PRIVATE pcl_pbmh GTest::gtest GTest::gtest_main)
  target_include_directories(${test_name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_options(${test_name} PRIVATE -Wall -Wextra)
  gtest_discover_tests(${test_name} DISCOVERY_MODE PRE_TEST
    WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    PROPERTIES ENVIRONMENT "PCL_PBMH_TOOL_DIR=${CMAKE_BINARY_DIR};PCL_PBMH_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endforeach()
# Tests of internal building blocks (src/*.h, not installed).
target_include_directories(test_coarse_space PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(test_instantiations PRIVATE ${PROJECT_SOURCE_DIR}/src) # instantiated_point_types.h
target_include_directories(test_blas_block_products PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_link_libraries(test_blas_block_products PRIVATE ${BLAS_LIBRARY}) # dgemm_ / dsyrk_ from the inline header
target_include_directories(test_radius_graph PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(test_sparse_block_product PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(test_heat_kernel_pair_kernel PRIVATE ${PROJECT_SOURCE_DIR}/src)
target_include_directories(test_weighted_squared_differences PRIVATE ${PROJECT_SOURCE_DIR}/src)

# ---- package checks (ctest scripts, not GoogleTest) ----
# package.xml: well-formed REP 149 format 3 and the same version as project(VERSION).
find_program(PCL_PBMH_XMLLINT xmllint DOC "xmllint (Debian libxml2-utils) for the package.xml test")
set(PCL_PBMH_PACKAGE_XML_ARGS
  -DXMLLINT=${PCL_PBMH_XMLLINT} -DPACKAGE_XML=${PROJECT_SOURCE_DIR}/package.xml
  -DEXPECTED_NAME=${PROJECT_NAME} -DEXPECTED_VERSION=${PROJECT_VERSION})
add_test(NAME package.xml_well_formed
  COMMAND ${CMAKE_COMMAND} ${PCL_PBMH_PACKAGE_XML_ARGS}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_package_xml.cmake)
add_test(NAME package.xml_checker_rejects_broken_files
  COMMAND ${CMAKE_COMMAND} ${PCL_PBMH_PACKAGE_XML_ARGS}
          -DSELFTEST_DIR=${CMAKE_CURRENT_BINARY_DIR}/package_xml_selftest
          -P ${CMAKE_CURRENT_SOURCE_DIR}/check_package_xml.cmake)

# Install into a scratch prefix, then find_package + build + run test/downstream/ against it.
# Needs the whole project built first (cmake --install installs every target).
add_test(NAME package.downstream_find_package
  COMMAND ${CMAKE_COMMAND}
          -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/downstream -DGENERATOR=${CMAKE_GENERATOR}
          -DCXX_COMPILER=${CMAKE_CXX_COMPILER} -DCONFIG=$<CONFIG>
          -P ${CMAKE_CURRENT_SOURCE_DIR}/downstream/run_downstream_test.cmake)
# The longest test (it compiles a project): a high COST makes `ctest -j` start it first, so the
# other tests run beside it instead of after it.
set_tests_properties(package.downstream_find_package PROPERTIES TIMEOUT 900 COST 10000)
