find_package(Catch2 2 REQUIRED)

# One Catch2 main shared by every test program.
add_library(pgnn_catch_main OBJECT catch_main.cpp)
target_link_libraries(pgnn_catch_main PUBLIC Catch2::Catch2 pgnn::pgnn pgnn_warnings)

# Every tests/test_*.cpp is its own program and its own ctest test.
file(GLOB PGNN_TEST_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src IN LISTS PGNN_TEST_SOURCES)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} $<TARGET_OBJECTS:pgnn_catch_main>)
  target_link_libraries(${name} PRIVATE Catch2::Catch2 pgnn::pgnn pgnn_warnings)
  target_compile_definitions(${name} PRIVATE
    PGNN_SOURCE_DIR="${PROJECT_SOURCE_DIR}" PGNN_BINARY_DIR="${PROJECT_BINARY_DIR}")
  add_test(NAME ${name} COMMAND ${name})
endforeach()

# A downstream project builds against the installed package.
add_test(NAME package_downstream
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DWORK_DIR=${PROJECT_BINARY_DIR}/package_test
          -DCXX=${CMAKE_CXX_COMPILER} -P ${CMAKE_CURRENT_SOURCE_DIR}/package_test/run.cmake)

# The real-time headers compile and run without exceptions.
add_executable(test_realtime_noexcept noexcept/realtime_noexcept.cpp)
target_link_libraries(test_realtime_noexcept PRIVATE pgnn::pgnn pgnn_warnings)
target_compile_options(test_realtime_noexcept PRIVATE -fno-exceptions)
add_test(NAME test_realtime_noexcept COMMAND test_realtime_noexcept)

# Tests that run the command-line tool need it built first.
if(TARGET pgnn_cli AND TARGET test_cli)
  add_dependencies(test_cli pgnn_cli)
endif()
