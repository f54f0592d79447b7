// Checked file writes for the simulator's executables (ffsim-rollout, ffsim-node): every write, the
// fsync and the close are checked; a target that exists and is not a regular file (a device, a FIFO,
// a directory, a symlink) is refused, never renamed over; the temporary PATH.partial (same directory)
// is removed on every failure path, so nothing half-written is left under either name.
#pragma once
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <string>

namespace ffm_io {

// Writes all of data to fd, retrying short writes and EINTR. False with errno set on failure.
inline bool write_all(int fd, const char* data, size_t n) {
  while (n > 0) {
    const ssize_t k = ::write(fd, data, n);
    if (k < 0 && errno == EINTR) continue;
    if (k <= 0) {
      if (k == 0) errno = EIO;
      return false;
    }
    data += k;
    n -= static_cast<size_t>(k);
  }
  return true;
}

// Empty when path may be written by write_file_atomic (absent, or a regular file), else why not.
inline std::string refuse_target(const std::string& path) {
  struct stat st;
  if (::lstat(path.c_str(), &st) != 0) {
    if (errno == ENOENT) return "";
    return "cannot inspect " + path + ": " + std::strerror(errno);
  }
  if (!S_ISREG(st.st_mode)) return path + " exists and is not a regular file: refusing to replace it";
  return "";
}

// PATH.partial in PATH's directory, filled by write_body(fd) (true on success, errno set on failure),
// fsynced, closed, renamed over PATH, the directory fsynced. On failure returns false with *why set, and
// no PATH.partial is left.
template <typename WriteBody>
inline bool write_file_atomic_with(const std::string& path, WriteBody write_body, std::string* why) {
  std::string refused = refuse_target(path);
  const std::string tmp = path + ".partial";
  if (refused.empty()) refused = refuse_target(tmp);
  if (!refused.empty()) {
    *why = refused;
    return false;
  }
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_NOFOLLOW | O_CLOEXEC, 0644);
  if (fd < 0) {
    *why = "cannot create " + tmp + ": " + std::strerror(errno);
    return false;
  }
  bool ok = write_body(fd);
  const char* step = "write";
  if (ok && ::fsync(fd) != 0) { ok = false; step = "fsync"; }
  const int saved = errno;
  if (::close(fd) != 0 && ok) { ok = false; step = "close"; }
  else errno = saved;
  if (ok && std::rename(tmp.c_str(), path.c_str()) != 0) { ok = false; step = "rename"; }
  if (!ok) {
    *why = std::string("cannot write ") + path + " (" + step + "): " + std::strerror(errno);
    ::unlink(tmp.c_str());
    return false;
  }
  const auto slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY | O_CLOEXEC);
  if (dfd >= 0) {  // durability of the rename; a directory that cannot be opened for this is not an error
    ::fsync(dfd);
    ::close(dfd);
  }
  return true;
}

// write_file_atomic_with for a string held in memory.
inline bool write_file_atomic(const std::string& path, const std::string& data, std::string* why) {
  return write_file_atomic_with(path, [&data](int fd) { return write_all(fd, data.data(), data.size()); }, why);
}

}  // namespace ffm_io
