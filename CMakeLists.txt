cmake_minimum_required(VERSION 3.16)
# The version has one source: the PGNN_VERSION_MAJOR/MINOR/PATCH lines of include/pgnn/version.hpp.
foreach(part MAJOR MINOR PATCH)
  file(STRINGS ${CMAKE_CURRENT_LIST_DIR}/include/pgnn/version.hpp PGNN_VERSION_LINE REGEX "^#define PGNN_VERSION_${part} +[0-9]+$")
  if(NOT PGNN_VERSION_LINE MATCHES "([0-9]+)$")
    message(FATAL_ERROR "include/pgnn/version.hpp: expected a line '#define PGNN_VERSION_${part} <number>'")
  endif()
  set(PGNN_VERSION_${part} ${CMAKE_MATCH_1})
endforeach()
project(pgnn VERSION ${PGNN_VERSION_MAJOR}.${PGNN_VERSION_MINOR}.${PGNN_VERSION_PATCH} LANGUAGES CXX)

# Options default to ON only when pgnn is the top-level project.
set(PGNN_IS_TOP_LEVEL OFF)
if(CMAKE_SOURCE_DIR STREQUAL PROJECT_SOURCE_DIR)
  set(PGNN_IS_TOP_LEVEL ON)
endif()
option(PGNN_BUILD_TESTS "Build the pgnn unit tests" ${PGNN_IS_TOP_LEVEL})
option(PGNN_BUILD_EXAMPLES "Build the pgnn examples and the pgnn command-line tool" ${PGNN_IS_TOP_LEVEL})
option(PGNN_BUILD_BENCHMARKS "Build the pgnn benchmarks" ${PGNN_IS_TOP_LEVEL})
option(PGNN_BUILD_FUZZERS "Build the libFuzzer targets (clang only)" OFF)
option(PGNN_NATIVE "Compile examples and benchmarks with -march=native" OFF)
option(PGNN_SANITIZE "Build tests with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)

add_library(pgnn INTERFACE)
add_library(pgnn::pgnn ALIAS pgnn)
target_compile_features(pgnn INTERFACE cxx_std_17)
target_include_directories(pgnn INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(pgnn INTERFACE Eigen3::Eigen)

# Warning flags for the project's own programs (not propagated to users).
add_library(pgnn_warnings INTERFACE)
if(CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(pgnn_warnings INTERFACE -Wall -Wextra -Wpedantic -Werror)
  if(PGNN_NATIVE)
    target_compile_options(pgnn_warnings INTERFACE -march=native)
  endif()
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    # GCC 12 reports false -Wmaybe-uninitialized inside its own AVX-512 intrinsics when they are
    # inlined with -march=native (GCC PR 105593); the headers silence it locally, but inlining
    # into the caller's frame escapes that.
    target_compile_options(pgnn_warnings INTERFACE $<$<BOOL:${PGNN_NATIVE}>:-Wno-maybe-uninitialized -Wno-uninitialized>)
  endif()
  if(PGNN_SANITIZE)
    # GCC's -Wmaybe-uninitialized is unreliable under -fsanitize (false reports in libstdc++'s
    # <regex>, used by Catch2); the normal builds keep it.
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
      target_compile_options(pgnn_warnings INTERFACE -Wno-maybe-uninitialized)
    endif()
    target_compile_options(pgnn_warnings INTERFACE -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
    if(CMAKE_CXX_COMPILER_ID MATCHES "Clang")
      # clang's pointer-overflow check flags an Eigen row or block of a matrix without columns (a
      # null data pointer plus an offset, never dereferenced). pgnn's own sites are guarded; Eigen's
      # internals are not ours to change. GCC's sanitizer build does not report it either.
      target_compile_options(pgnn_warnings INTERFACE -fno-sanitize=pointer-overflow)
    endif()
    target_link_options(pgnn_warnings INTERFACE -fsanitize=address,undefined)
  endif()
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
install(TARGETS pgnn EXPORT pgnnTargets)
install(DIRECTORY include/pgnn DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT pgnnTargets NAMESPACE pgnn:: DESTINATION ${CMAKE_INSTALL_DATADIR}/pgnn/cmake)
configure_package_config_file(cmake/pgnnConfig.cmake.in
  ${PROJECT_BINARY_DIR}/pgnnConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_DATADIR}/pgnn/cmake)
# Header-only: the package is architecture independent.
write_basic_package_version_file(${PROJECT_BINARY_DIR}/pgnnConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/pgnnConfig.cmake ${PROJECT_BINARY_DIR}/pgnnConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_DATADIR}/pgnn/cmake)

if(PGNN_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(PGNN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(PGNN_BUILD_BENCHMARKS)
  add_subdirectory(tests/benchmarks)
endif()
if(PGNN_BUILD_FUZZERS)
  add_subdirectory(tests/fuzz)
endif()
