#pragma once
// File helpers for pgnn's tools: crash-safe writes (temp file + fsync + rename, so a reader never
// sees a half-written model), directory creation, and a bounded whole-file reader.
#include <pgnn/error.hpp>

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdio>
#include <filesystem>
#include <string>
#include <system_error>

#if defined(_WIN32)
#include <fstream>
#else
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>
#endif

namespace pgnn {

namespace detail {
inline std::string errno_text(int e) { return std::system_category().message(e); }
}  // namespace detail

// Writes `content` to `path` so that `path` holds either its old content or the complete new one,
// even if the process or the machine dies midway. Throws pgnn::Error naming the path on failure,
// after removing the temporary file.
inline void write_file_atomic(const std::string& path, const std::string& content) {
  static std::atomic<unsigned long> counter{0};
  const std::string fail_prefix = path + ": cannot write file: ";
#if defined(_WIN32)
  const std::string tmp = path + ".tmp." + std::to_string(counter++);
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(content.data(), static_cast<std::streamsize>(content.size()));
    out.flush();
    if (!out) {
      out.close();
      std::error_code ignored;
      std::filesystem::remove(tmp, ignored);
      throw Error(fail_prefix + "cannot write temporary file '" + tmp + "'");
    }
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) {
    std::error_code ignored;
    std::filesystem::remove(tmp, ignored);
    throw Error(fail_prefix + ec.message());
  }
#else
  std::string tmp;
  int fd = -1;
  // O_EXCL: never reuse a stale temp file left by a crashed process with the same pid.
  for (int attempt = 0; attempt < 100 && fd < 0; ++attempt) {
    tmp = path + ".tmp." + std::to_string(static_cast<long>(::getpid())) + "." + std::to_string(counter++);
    fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd < 0 && errno != EEXIST) break;
  }
  if (fd < 0) {
    throw Error(fail_prefix + "cannot create temporary file '" + tmp + "': " + detail::errno_text(errno));
  }
  auto fail = [&](const char* step, int e) {
    if (fd >= 0) ::close(fd);
    ::unlink(tmp.c_str());
    throw Error(fail_prefix + step + ": " + detail::errno_text(e));
  };
  // Keep the permissions of a file we replace (open() applied the umask to 0666).
  struct stat old_stat {};
  if (::stat(path.c_str(), &old_stat) == 0 && S_ISREG(old_stat.st_mode)) {
    if (::fchmod(fd, old_stat.st_mode & 07777) != 0) fail("chmod", errno);
  }
  const char* data = content.data();
  std::size_t left = content.size();
  while (left > 0) {
    const ssize_t n = ::write(fd, data, left);
    if (n < 0) {
      if (errno == EINTR) continue;
      fail("write", errno);
    }
    data += n;
    left -= static_cast<std::size_t>(n);
  }
  if (::fsync(fd) != 0) fail("fsync", errno);
  const int closed = ::close(fd);
  fd = -1;
  if (closed != 0) fail("close", errno);
  if (::rename(tmp.c_str(), path.c_str()) != 0) fail("rename", errno);
  // Make the rename itself durable; best effort (some file systems refuse to fsync directories).
  std::string dir = std::filesystem::path(path).parent_path().string();
  if (dir.empty()) dir = ".";
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {
    (void)::fsync(dfd);
    ::close(dfd);
  }
#endif
}

// Creates `dir` and its missing parents. An empty string means the current directory (so that
// make_directories(path.parent_path()) works for bare file names).
inline void make_directories(const std::string& dir) {
  if (dir.empty()) return;
  std::error_code ec;
  std::filesystem::create_directories(dir, ec);
  if (ec) throw Error(dir + ": cannot create directory: " + ec.message());
  if (!std::filesystem::is_directory(dir, ec)) {
    throw Error(dir + ": cannot create directory: a non-directory with that name exists");
  }
}

// Reads a whole file; rejects files larger than `max_bytes` before allocating for them.
inline std::string read_text_file(const std::string& path, std::size_t max_bytes) {
  const std::string limit_text =
      max_bytes % (1024 * 1024) == 0 ? std::to_string(max_bytes / (1024 * 1024)) + " MiB" : std::to_string(max_bytes) + " bytes";
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec) throw Error(path + ": cannot open file: " + ec.message());
  if (std::filesystem::is_directory(status)) throw Error(path + ": cannot read file: is a directory");
  if (std::filesystem::is_regular_file(status)) {
    const auto size = std::filesystem::file_size(path, ec);
    if (!ec && size > max_bytes) {
      throw Error(path + ": file is too large (" + std::to_string(size) + " bytes, limit " + limit_text + ")");
    }
  }
  std::FILE* f = std::fopen(path.c_str(), "rb");
  if (f == nullptr) throw Error(path + ": cannot open file: " + detail::errno_text(errno));
  std::string text;
  char buffer[65536];
  for (;;) {
    const std::size_t n = std::fread(buffer, 1, sizeof buffer, f);
    text.append(buffer, n);
    if (text.size() > max_bytes) {
      std::fclose(f);
      throw Error(path + ": file is too large (limit " + limit_text + ")");
    }
    if (n < sizeof buffer) break;
  }
  const bool failed = std::ferror(f) != 0;
  const int e = errno;
  std::fclose(f);
  if (failed) throw Error(path + ": cannot read file: " + detail::errno_text(e));
  return text;
}

}  // namespace pgnn
