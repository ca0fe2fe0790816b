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
