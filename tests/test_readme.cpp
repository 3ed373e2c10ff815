// The C++ program of README.md ("Using the library"), compiled and run: tests/CMakeLists.txt
// copies it out of README.md into readme_snippet.cpp whenever README.md changes, so the README's
// code cannot drift from the library.
#define main f6d_readme_main
#include "readme_snippet.cpp"
#undef main

#include <catch2/catch.hpp>

TEST_CASE("README: the program of 'Using the library' compiles and returns 0") {
  REQUIRE(f6d_readme_main() == 0);
}
