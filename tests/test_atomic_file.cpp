#include <pgnn/io/atomic_file.hpp>

#include <catch2/catch.hpp>

#include "support/test_support.hpp"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/stat.h>
#include <unistd.h>
#include <vector>

namespace fs = std::filesystem;
using Catch::Matchers::Contains;

using pgnn_test::error_of;

namespace {

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<std::string> entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  std::sort(names.begin(), names.end());
  return names;
}

}  // namespace

TEST_CASE("write_file_atomic creates and replaces files", "[atomic_file]") {
  pgnn_test::TempDir dir("atomic");
  const fs::path target = dir.path / "model.json";
  pgnn::write_file_atomic(target.string(), "first");
  CHECK(slurp(target) == "first");
  fs::permissions(target, fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read);
  std::string big(3'000'000, 'x');
  big[12345] = '\0';
  pgnn::write_file_atomic(target.string(), big);
  CHECK(slurp(target) == big);
  pgnn::write_file_atomic(target.string(), "");
  CHECK(slurp(target).empty());
  // The mode of a replaced file is kept; no temp files are left behind.
  CHECK(fs::status(target).permissions() == (fs::perms::owner_read | fs::perms::owner_write | fs::perms::group_read));
  CHECK(entries(dir.path) == std::vector<std::string>{"model.json"});
}

TEST_CASE("write_file_atomic failures name the path and leave nothing behind", "[atomic_file]") {
  pgnn_test::TempDir dir("atomic");
  // Target is a directory: the rename fails, the temp file is removed, the directory survives.
  const fs::path sub = dir.path / "sub";
  fs::create_directories(sub);
  std::string msg = error_of([&] { pgnn::write_file_atomic(sub.string(), "data"); });
  CHECK_THAT(msg, Contains(sub.string() + ": cannot write file: rename: Is a directory"));
  CHECK(entries(dir.path) == std::vector<std::string>{"sub"});
  CHECK(fs::is_directory(sub));
  CHECK(fs::is_empty(sub));

  // Missing parent directory.
  const fs::path nowhere = dir.path / "no" / "such" / "model.json";
  msg = error_of([&] { pgnn::write_file_atomic(nowhere.string(), "data"); });
  CHECK_THAT(msg, Contains(nowhere.string() + ": cannot write file: cannot create temporary file"));
  CHECK_THAT(msg, Contains("No such file or directory"));

  // Parent is a regular file.
  const fs::path file = dir.path / "plain";
  std::ofstream(file) << "keep";
  msg = error_of([&] { pgnn::write_file_atomic((file / "x.json").string(), "data"); });
  CHECK_THAT(msg, Contains((file / "x.json").string() + ": cannot write file"));
  CHECK_THAT(msg, Contains("Not a directory"));
  CHECK(slurp(file) == "keep");
  CHECK(entries(dir.path) == std::vector<std::string>{"plain", "sub"});

  // Read-only directory (permissions do not bind root): the old content stays intact.
  if (::geteuid() != 0) {
    const fs::path ro = dir.path / "ro";
    fs::create_directories(ro);
    const fs::path target = ro / "model.json";
    std::ofstream(target) << "old";
    fs::permissions(ro, fs::perms::owner_read | fs::perms::owner_exec);
    msg = error_of([&] { pgnn::write_file_atomic(target.string(), "new"); });
    CHECK_THAT(msg, Contains(target.string() + ": cannot write file"));
    CHECK_THAT(msg, Contains("Permission denied"));
    fs::permissions(ro, fs::perms::owner_all);
    CHECK(slurp(target) == "old");
    CHECK(entries(ro) == std::vector<std::string>{"model.json"});
  }
}

TEST_CASE("write_file_atomic over a non-empty directory removes the temp file", "[atomic_file]") {
  pgnn_test::TempDir dir("atomic");
  const fs::path busy = dir.path / "busy";
  fs::create_directories(busy / "inner");
  CHECK_THAT(error_of([&] { pgnn::write_file_atomic(busy.string(), "x"); }), Contains(busy.string() + ": cannot write file"));
  CHECK(entries(dir.path) == std::vector<std::string>{"busy"});
}

TEST_CASE("make_directories", "[atomic_file]") {
  pgnn_test::TempDir dir("atomic");
  const fs::path deep = dir.path / "a" / "b" / "c";
  pgnn::make_directories(deep.string());
  CHECK(fs::is_directory(deep));
  pgnn::make_directories(deep.string());  // existing is fine
  pgnn::make_directories("");             // current directory
  const fs::path file = dir.path / "file";
  std::ofstream(file) << "x";
  CHECK_THAT(error_of([&] { pgnn::make_directories(file.string()); }), Contains(file.string() + ": cannot create directory"));
  CHECK_THAT(error_of([&] { pgnn::make_directories((file / "sub").string()); }),
             Contains((file / "sub").string() + ": cannot create directory"));
}

TEST_CASE("read_text_file", "[atomic_file]") {
  pgnn_test::TempDir dir("atomic");
  const fs::path p = dir.path / "t.txt";
  pgnn::write_file_atomic(p.string(), std::string("a\0b", 3));
  CHECK(pgnn::read_text_file(p.string(), 100) == std::string("a\0b", 3));
  CHECK(pgnn::read_text_file(p.string(), 3).size() == 3);
  CHECK_THAT(error_of([&] { pgnn::read_text_file(p.string(), 2); }),
             Contains(p.string() + ": file is too large (3 bytes, limit 2 bytes)"));
  CHECK_THAT(error_of([&] { pgnn::read_text_file((dir.path / "none").string(), 2); }),
             Contains((dir.path / "none").string() + ": cannot open file: No such file or directory"));
}
