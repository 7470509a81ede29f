#pragma once
// Small helpers shared by the IO tests: the message of an expected pgnn::Error, and a scratch
// directory removed with everything in it (write bits restored first) when the test ends.
#include <catch2/catch.hpp>

#include <filesystem>
#include <string>
#include <system_error>
#include <unistd.h>

#include <pgnn/error.hpp>

namespace pgnn_test {

template <class F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const pgnn::Error& e) {
    return e.what();
  }
  FAIL("expected a pgnn::Error");
  return "";
}

struct TempDir {
  std::filesystem::path path;
  explicit TempDir(const std::string& name) {
    static int counter = 0;
    path = std::filesystem::temp_directory_path() /
           ("pgnn-test-" + name + "-" + std::to_string(::getpid()) + "-" + std::to_string(counter++));
    std::filesystem::remove_all(path);
    std::filesystem::create_directories(path);
  }
  ~TempDir() {
    std::error_code ec;
    std::filesystem::permissions(path, std::filesystem::perms::owner_all, std::filesystem::perm_options::add, ec);
    std::filesystem::remove_all(path, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
};

}  // namespace pgnn_test
