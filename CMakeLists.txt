cmake_minimum_required(VERSION 3.16)
project(f6d VERSION 0.1.0 DESCRIPTION "fisheye6d: wide-angle stereo and 6D Vision" LANGUAGES CXX)

# ---------------------------------------------------------------------------------------------
# Options. Tests, examples and benchmarks default to on only when f6d is the top-level project,
# so that add_subdirectory(fisheye6d) in a consumer builds nothing but the interface targets.
# ---------------------------------------------------------------------------------------------
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(F6D_IS_TOP_LEVEL ON)
else()
  set(F6D_IS_TOP_LEVEL OFF)
endif()

option(F6D_BUILD_TESTS "Build the Catch2 test suite" ${F6D_IS_TOP_LEVEL})
option(F6D_BUILD_EXAMPLES "Build the examples and command-line tools" ${F6D_IS_TOP_LEVEL})
option(F6D_BUILD_BENCHMARKS "Build the Google Benchmark micro-benchmarks" ${F6D_IS_TOP_LEVEL})
option(F6D_WARNINGS_AS_ERRORS "Treat compiler warnings of f6d's own targets as errors" OFF)
option(F6D_NATIVE "Compile f6d's own executables with -march=native (enables AVX2/AVX-512 paths)" OFF)
set(F6D_DATA_DIR "${PROJECT_SOURCE_DIR}/../shared/data"
    CACHE PATH "Folder with the shared real datasets (Middlebury, fisheye calibration sets, ...)")

if(F6D_IS_TOP_LEVEL)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
  set(CMAKE_RUNTIME_OUTPUT_DIRECTORY "${PROJECT_BINARY_DIR}/bin")
  set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

# ---------------------------------------------------------------------------------------------
# f6d::f6d -- the header-only core: Eigen 3.4 and the standard library only.
# ---------------------------------------------------------------------------------------------
add_library(f6d INTERFACE)
add_library(f6d::f6d ALIAS f6d)
target_include_directories(f6d INTERFACE $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
                                         $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(f6d INTERFACE Eigen3::Eigen Threads::Threads)
target_compile_features(f6d INTERFACE cxx_std_17)

# ---------------------------------------------------------------------------------------------
# f6d::io -- f6d/io/image_io.hpp, which needs the stb headers (Debian: libstb-dev).
# ---------------------------------------------------------------------------------------------
include(cmake/f6dFindStb.cmake)
if(F6D_STB_INCLUDE_DIR)
  add_library(f6d_io INTERFACE)
  add_library(f6d::io ALIAS f6d_io)
  set_target_properties(f6d_io PROPERTIES EXPORT_NAME io)
  target_link_libraries(f6d_io INTERFACE f6d)
  target_include_directories(f6d_io SYSTEM INTERFACE $<BUILD_INTERFACE:${F6D_STB_INCLUDE_DIR}>)
  set(F6D_HAVE_IO ON)
else()
  message(STATUS "f6d: stb headers not found, f6d::io (image file I/O) is not available")
  set(F6D_HAVE_IO OFF)
endif()

# ---------------------------------------------------------------------------------------------
# f6d::yaml -- f6d/io/rig_file.hpp (rig files), needs yaml-cpp (Debian: libyaml-cpp-dev).
# Used by the tools; not part of the core.
# ---------------------------------------------------------------------------------------------
find_package(yaml-cpp QUIET)
if(yaml-cpp_FOUND)
  add_library(f6d_yaml INTERFACE)
  add_library(f6d::yaml ALIAS f6d_yaml)
  set_target_properties(f6d_yaml PROPERTIES EXPORT_NAME yaml)
  target_link_libraries(f6d_yaml INTERFACE f6d yaml-cpp)
  set(F6D_HAVE_YAML ON)
else()
  message(STATUS "f6d: yaml-cpp not found, f6d::yaml (rig files) and the tools that need it are not built")
  set(F6D_HAVE_YAML OFF)
endif()

# ---------------------------------------------------------------------------------------------
# f6d::json -- f6d/io/basalt_json.hpp (basalt calibration JSON), needs nlohmann/json (Debian:
# nlohmann-json3-dev) and f6d::yaml (for AnyStereoRig of rig_file.hpp).
# ---------------------------------------------------------------------------------------------
find_package(nlohmann_json 3 QUIET)
if(nlohmann_json_FOUND AND F6D_HAVE_YAML)
  add_library(f6d_json INTERFACE)
  add_library(f6d::json ALIAS f6d_json)
  set_target_properties(f6d_json PROPERTIES EXPORT_NAME json)
  target_link_libraries(f6d_json INTERFACE f6d_yaml nlohmann_json::nlohmann_json)
  set(F6D_HAVE_JSON ON)
else()
  message(STATUS "f6d: nlohmann_json or yaml-cpp not found, f6d::json (basalt calibration JSON) is not available")
  set(F6D_HAVE_JSON OFF)
endif()

# ---------------------------------------------------------------------------------------------
# Flags for f6d's own executables (tests, examples, tools, benchmarks).
# ---------------------------------------------------------------------------------------------
add_library(f6d_dev_flags INTERFACE)
target_compile_options(f6d_dev_flags INTERFACE -Wall -Wextra -Wpedantic -Wshadow)
if(F6D_WARNINGS_AS_ERRORS)
  target_compile_options(f6d_dev_flags INTERFACE -Werror)
endif()
if(F6D_NATIVE)
  target_compile_options(f6d_dev_flags INTERFACE -march=native)
  # GCC 12's AVX-512 intrinsic headers initialise "undefined" vectors from themselves
  # (_mm512_undefined_pd), which -Wmaybe-uninitialized reports inside every inlined Eigen
  # reduction (GCC bug 105593, fixed in GCC 13).
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(f6d_dev_flags INTERFACE -Wno-maybe-uninitialized)
  endif()
endif()
# A string that benchmarks print next to every figure.
string(TOUPPER "${CMAKE_BUILD_TYPE}" _f6d_bt)
set(F6D_COMPILER_FLAGS_STRING "${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION} ${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_f6d_bt}}")
if(F6D_NATIVE)
  string(APPEND F6D_COMPILER_FLAGS_STRING " -march=native")
endif()

if(F6D_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(F6D_BUILD_EXAMPLES)
  add_subdirectory(examples)
  add_subdirectory(tools)
endif()
if(F6D_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()

# ---------------------------------------------------------------------------------------------
# Install and export: find_package(f6d) gives f6d::f6d (and f6d::io when stb was found).
# ---------------------------------------------------------------------------------------------
install(DIRECTORY include/f6d DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
set(_f6d_export_targets f6d)
if(F6D_HAVE_IO)
  list(APPEND _f6d_export_targets f6d_io)
endif()
if(F6D_HAVE_YAML)
  list(APPEND _f6d_export_targets f6d_yaml)
endif()
if(F6D_HAVE_JSON)
  list(APPEND _f6d_export_targets f6d_json)
endif()
install(TARGETS ${_f6d_export_targets} EXPORT f6dTargets)
install(EXPORT f6dTargets NAMESPACE f6d:: DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/f6d)
configure_package_config_file(cmake/f6dConfig.cmake.in ${PROJECT_BINARY_DIR}/f6dConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/f6d)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/f6dConfigVersion.cmake
                                 COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/f6dConfig.cmake ${PROJECT_BINARY_DIR}/f6dConfigVersion.cmake
              cmake/f6dFindStb.cmake
        DESTINATION ${CMAKE_INSTALL_DATADIR}/cmake/f6d)
