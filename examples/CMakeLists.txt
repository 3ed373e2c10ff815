# Examples and the main demo. Each examples/<name>.cpp becomes <build>/bin/f6d-<name>.
file(GLOB F6D_EXAMPLE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS F6D_EXAMPLE_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  # minimal_pipeline reads PNG files and a rig file: it needs f6d::io and f6d::yaml.
  if(name STREQUAL "minimal_pipeline" AND NOT (TARGET f6d::io AND TARGET f6d::yaml))
    continue()
  endif()
  string(REPLACE "_" "-" exe "f6d-${name}")
  add_executable(${exe} ${src})
  target_link_libraries(${exe} PRIVATE f6d::f6d f6d_dev_flags)
  if(TARGET f6d::io)
    target_link_libraries(${exe} PRIVATE f6d::io)
  endif()
  if(TARGET f6d::yaml)
    target_link_libraries(${exe} PRIVATE f6d::yaml)
    target_compile_definitions(${exe} PRIVATE F6D_HAVE_YAML=1)
  endif()
endforeach()

# The minimal example on the demo's output (the demo writes left.png, right.png, rig.yaml).
if(F6D_BUILD_TESTS AND TARGET f6d-demo AND TARGET f6d-minimal-pipeline)
  add_test(NAME example_minimal_pipeline
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/minimal_pipeline.sh
                   $<TARGET_FILE_DIR:f6d-demo> ${CMAKE_CURRENT_BINARY_DIR}/test-minimal-pipeline)
  set_tests_properties(example_minimal_pipeline PROPERTIES TIMEOUT 600)
endif()
