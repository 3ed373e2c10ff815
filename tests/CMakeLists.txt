find_package(Catch2 2 REQUIRED)
include(Catch)

# The Catch2 main is compiled once and shared by every test executable.
add_library(f6d_catch_main OBJECT catch_main.cpp)
target_link_libraries(f6d_catch_main PUBLIC Catch2::Catch2)

# tests/test_readme.cpp runs the C++ program of README.md's "Using the library" section, copied
# out of README.md here (CMake configures again whenever README.md changes). A README without
# that program gives a snippet that fails to compile, naming the problem.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/README.md)
file(READ ${PROJECT_SOURCE_DIR}/README.md _f6d_readme)
set(_f6d_snippet "#error \"README.md: no ```cpp block in the 'Using the library' section\"\n")
string(FIND "${_f6d_readme}" "## Using the library" _f6d_at)
if(_f6d_at GREATER -1)
  string(SUBSTRING "${_f6d_readme}" ${_f6d_at} -1 _f6d_readme)
  string(FIND "${_f6d_readme}" "```cpp\n" _f6d_at)
  if(_f6d_at GREATER -1)
    math(EXPR _f6d_at "${_f6d_at} + 7")
    string(SUBSTRING "${_f6d_readme}" ${_f6d_at} -1 _f6d_readme)
    string(FIND "${_f6d_readme}" "\n```" _f6d_end)
    if(_f6d_end GREATER -1)
      math(EXPR _f6d_end "${_f6d_end} + 1")
      string(SUBSTRING "${_f6d_readme}" 0 ${_f6d_end} _f6d_snippet)
    endif()
  endif()
endif()
file(WRITE ${CMAKE_CURRENT_BINARY_DIR}/readme/readme_snippet.cpp.tmp
     "// Copied from README.md by tests/CMakeLists.txt; edit README.md instead.\n${_f6d_snippet}")
configure_file(${CMAKE_CURRENT_BINARY_DIR}/readme/readme_snippet.cpp.tmp
               ${CMAKE_CURRENT_BINARY_DIR}/readme/readme_snippet.cpp COPYONLY)

# Each tests/test_*.cpp becomes one executable in <build>/bin; each of its TEST_CASEs becomes one
# CTest test. A test that needs ../shared/data and does not find it exits with code 77, which
# CTest reports as skipped.
# F6D_SKIP_TESTS (a list of names like test_sim_gt) leaves those programs out of this build.
set(F6D_SKIP_TESTS "" CACHE STRING "test programs (e.g. test_sim_gt) not built here")
file(GLOB F6D_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src IN LISTS F6D_TEST_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  if(name IN_LIST F6D_SKIP_TESTS)
    continue()
  endif()
  string(REPLACE "test_" "f6d-test-" exe ${name})
  string(REPLACE "_" "-" exe ${exe})
  add_executable(${exe} ${src} $<TARGET_OBJECTS:f6d_catch_main>)
  target_link_libraries(${exe} PRIVATE f6d::f6d f6d_dev_flags Catch2::Catch2)
  if(TARGET f6d::io)
    target_link_libraries(${exe} PRIVATE f6d::io)
  endif()
  if(TARGET f6d::yaml)
    target_link_libraries(${exe} PRIVATE f6d::yaml)
  endif()
  if(TARGET f6d::json)
    target_link_libraries(${exe} PRIVATE f6d::json)
  endif()
  target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  if(name STREQUAL "test_readme")
    target_include_directories(${exe} PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/readme)
  endif()
  target_compile_definitions(${exe} PRIVATE F6D_TEST_DATA_DIR="${F6D_DATA_DIR}"
                                            F6D_TEST_SOURCE_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
  catch_discover_tests(${exe} TEST_PREFIX "${name}: " PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
endforeach()
