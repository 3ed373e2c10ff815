# Command-line tools. Each tools/<name>.cpp becomes <build>/bin/f6d-<name>.
file(GLOB F6D_TOOL_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
foreach(src IN LISTS F6D_TOOL_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  string(REPLACE "_" "-" exe "f6d-${name}")
  add_executable(${exe} ${src})
  target_link_libraries(${exe} PRIVATE f6d::f6d f6d_dev_flags)
  if(TARGET f6d::io)
    target_link_libraries(${exe} PRIVATE f6d::io)
  endif()
  if(TARGET f6d::yaml)
    target_link_libraries(${exe} PRIVATE f6d::yaml)
  endif()
  if(TARGET f6d::json)
    target_link_libraries(${exe} PRIVATE f6d::json)
    target_compile_definitions(${exe} PRIVATE F6D_TOOLS_HAVE_JSON=1)
  endif()
endforeach()

# End-to-end tests of the tools (tests/tools/*.sh; exit code 77 = skipped, data missing).
if(F6D_BUILD_TESTS AND TARGET f6d-stereo AND TARGET f6d-eval-stereo AND TARGET f6d-demo
   AND TARGET f6d-eval-synthetic)
  foreach(case IN ITEMS errors middlebury demo ros synthetic isa)
    add_test(NAME tool_f6d_stereo_${case}
             COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/stereo_tool.sh ${case}
                     $<TARGET_FILE_DIR:f6d-stereo> ${F6D_DATA_DIR}
                     ${CMAKE_CURRENT_BINARY_DIR}/test-stereo-${case})
    set_tests_properties(tool_f6d_stereo_${case} PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
  endforeach()
endif()

if(F6D_BUILD_TESTS AND TARGET f6d-calibrate AND TARGET f6d-demo)
  add_test(NAME tool_f6d_calibrate
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/calibrate_tool.sh
                   $<TARGET_FILE_DIR:f6d-calibrate> ${F6D_DATA_DIR}
                   ${CMAKE_CURRENT_BINARY_DIR}/test-calibrate)
  set_tests_properties(tool_f6d_calibrate PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
endif()

if(F6D_BUILD_TESTS AND TARGET f6d-track AND TARGET f6d-demo)
  add_test(NAME tool_f6d_track
           COMMAND bash ${PROJECT_SOURCE_DIR}/tests/tools/track_tool.sh
                   $<TARGET_FILE_DIR:f6d-track> ${CMAKE_CURRENT_BINARY_DIR}/test-track)
  set_tests_properties(tool_f6d_track PROPERTIES TIMEOUT 600)
endif()
