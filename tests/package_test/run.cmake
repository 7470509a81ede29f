# Installs pgnn into a scratch prefix and builds a downstream project with find_package(pgnn).
file(REMOVE_RECURSE ${WORK_DIR})
foreach(step
    "${CMAKE_COMMAND};-S;${SOURCE_DIR};-B;${WORK_DIR}/pgnn-build;-DPGNN_BUILD_TESTS=OFF;-DPGNN_BUILD_EXAMPLES=OFF;-DPGNN_BUILD_BENCHMARKS=OFF;-DCMAKE_INSTALL_PREFIX=${WORK_DIR}/prefix;-DCMAKE_CXX_COMPILER=${CXX}"
    "${CMAKE_COMMAND};--install;${WORK_DIR}/pgnn-build"
    "${CMAKE_COMMAND};-S;${SOURCE_DIR}/tests/package_test;-B;${WORK_DIR}/app-build;-DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix;-DCMAKE_CXX_COMPILER=${CXX}"
    "${CMAKE_COMMAND};--build;${WORK_DIR}/app-build"
    "${WORK_DIR}/app-build/downstream_app")
  execute_process(COMMAND ${step} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "step failed (${rc}): ${step}\n${out}\n${err}")
  endif()
endforeach()
message(STATUS "downstream project built and ran against the installed pgnn package")
