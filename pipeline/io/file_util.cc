#include "pipeline/io/file_util.h"

#include <fcntl.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>

#include "common/check.h"

namespace cotreg {

std::string io_read_file(const std::string& path) {
  if (io_is_dir(path)) throw Error(path + ": is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw Error(path + ": cannot open (" + std::strerror(errno) + ")");
  in.seekg(0, std::ios::end);
  const std::streamoff size = in.tellg();
  if (size < 0) throw Error(path + ": cannot determine the file size (not a regular file?)");
  in.seekg(0, std::ios::beg);
  std::string bytes(static_cast<std::size_t>(size), '\0');
  if (size > 0 && !in.read(bytes.data(), size)) throw Error(path + ": read failed");
  return bytes;
}

namespace {

// A character device or a FIFO (/dev/null, /dev/stdout, a named pipe) is a stream, not a file to
// replace: the bytes go to it directly. Renaming over it would put a regular file where the
// device was (as root, over /dev/null itself).
void write_all(int fd, const std::string& path, std::string_view bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::write(fd, bytes.data() + done, bytes.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) throw Error(path + ": write failed (" + std::strerror(n < 0 ? errno : EIO) + ")");
    done += static_cast<std::size_t>(n);
  }
}

void write_stream(const std::string& path, std::string_view bytes) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CLOEXEC);
  if (fd < 0) throw Error(path + ": cannot open for writing (" + std::strerror(errno) + ")");
  try {
    write_all(fd, path, bytes);
  } catch (const Error&) {
    ::close(fd);
    throw;
  }
  if (::close(fd) != 0) throw Error(path + ": write failed (" + std::strerror(errno) + ")");
}

// The descriptor `path` names when it is one of this process's own (/dev/stdout, /dev/stderr,
// /dev/fd/N, /proc/self/fd/N), else -1. Those are written through the descriptor itself: opening
// the name again would start at offset 0 of a redirected file (`--out /dev/stdout > log` would
// overwrite the report printed before it), and replacing it would unlink the file the shell holds.
int own_descriptor(const std::string& path) {
  if (path == "/dev/stdout") return 1;
  if (path == "/dev/stderr") return 2;
  for (const char* prefix : {"/dev/fd/", "/proc/self/fd/"}) {
    const std::string_view p(prefix);
    long long fd = -1;
    if (path.size() > p.size() && path.compare(0, p.size(), p) == 0 &&
        io_parse_int64(std::string_view(path).substr(p.size()), &fd) && fd >= 0 && fd <= 1 << 20)
      return static_cast<int>(fd);
  }
  return -1;
}

// The file a write of `path` replaces: a symbolic link's final target (a dangling link's too), so
// that the link stays a link and its file gets the bytes; `path` itself otherwise.
std::string link_target(const std::string& path) {
  std::string p = path;
  for (int hops = 0; hops < 40; ++hops) {  // Linux's own limit (ELOOP)
    struct stat st;
    if (::lstat(p.c_str(), &st) != 0 || !S_ISLNK(st.st_mode)) return p;
    std::string target(static_cast<std::size_t>(st.st_size > 0 ? st.st_size : 4096), '\0');
    const ssize_t n = ::readlink(p.c_str(), target.data(), target.size());
    if (n <= 0) return p;
    target.resize(static_cast<std::size_t>(n));
    p = target.front() == '/' ? target : io_parent_dir(p) + "/" + target;
  }
  throw Error(path + ": too many levels of symbolic links");
}

}  // namespace

void io_write_file_atomic(const std::string& path_in, std::string_view bytes) {
  if (const int fd = own_descriptor(path_in); fd >= 0 && ::fcntl(fd, F_GETFD) != -1) {
    std::cout.flush();  // what the command printed before comes first
    std::fflush(nullptr);
    return write_all(fd, path_in, bytes);
  }
  struct stat st;
  if (::stat(path_in.c_str(), &st) == 0) {  // follows links: a link to a stream
    if (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode)) return write_stream(path_in, bytes);
    if (S_ISBLK(st.st_mode) || S_ISSOCK(st.st_mode))
      throw Error(path_in + ": is a block device or a socket, not a file to write");
  }
  const std::string path = link_target(path_in);
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  std::FILE* f = std::fopen(tmp.c_str(), "wb");
  if (!f)
    throw Error(path_in + ": cannot create temporary " + tmp + " (" + std::strerror(errno) + ")");
  // The first failing step's errno names the cause (no space left, file too large, I/O error).
  // fsync before the rename: after a crash the name holds the old bytes or all the new ones,
  // never a renamed file whose data had not reached the disk.
  int why = 0;
  if (!bytes.empty() && std::fwrite(bytes.data(), 1, bytes.size(), f) != bytes.size()) why = errno != 0 ? errno : EIO;
  if (std::fflush(f) != 0 && why == 0) why = errno;
  if (::fsync(::fileno(f)) != 0 && why == 0 && errno != EINVAL) why = errno;  // EINVAL: cannot sync (a pipe)
  if (std::fclose(f) != 0 && why == 0) why = errno;
  if (why != 0) {
    std::remove(tmp.c_str());
    throw Error(path_in + ": write failed (" + std::strerror(why) + "); " +
                (io_is_file(path) ? "the existing file is unchanged" : "no file written"));
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(tmp.c_str());
    throw Error(path_in + ": cannot rename temporary into place (" + why + ")");
  }
}

FolderLock& FolderLock::operator=(FolderLock&& o) noexcept {
  if (this != &o) {
    if (fd >= 0) ::close(fd);
    fd = o.fd;
    o.fd = -1;
  }
  return *this;
}

FolderLock::~FolderLock() {
  if (fd >= 0) ::close(fd);  // closing the descriptor releases the flock
}

FolderLock io_lock_folder(const std::string& dir, const std::string& what) {
  const std::string path = dir + "/.cotreg.lock";
  FolderLock lock;
  lock.fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock.fd < 0) throw Error(dir + ": cannot create the lock file " + path + " (" + std::strerror(errno) + ")");
  if (::flock(lock.fd, LOCK_EX | LOCK_NB) != 0) {
    const int why = errno;
    std::string holder;
    try {
      holder = io_read_file(path);
    } catch (const Error&) {
    }
    while (!holder.empty() && (holder.back() == '\n' || holder.back() == '\r')) holder.pop_back();
    if (why == EWOULDBLOCK)
      throw Error(dir + ": in use by another cotreg process (" + (holder.empty() ? "unknown" : holder) +
                  "); wait for it or choose another folder");
    return lock;  // a filesystem without flock (ENOLCK, ENOTSUP): the run goes on unguarded
  }
  const std::string me = "pid " + std::to_string(::getpid()) + ": " + what + "\n";
  // Best effort: the message of a refused second process; the lock itself is the flock.
  if (::ftruncate(lock.fd, 0) == 0) {
    const ssize_t n = ::pwrite(lock.fd, me.data(), me.size(), 0);
    (void)n;
  }
  return lock;
}

bool io_is_file(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

std::string io_parent_dir(const std::string& path) {
  const std::size_t slash = path.find_last_of('/');
  return slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
}

bool io_same_file(const std::string& a, const std::string& b) {
  struct stat sa, sb;
  return ::stat(a.c_str(), &sa) == 0 && ::stat(b.c_str(), &sb) == 0 && sa.st_dev == sb.st_dev && sa.st_ino == sb.st_ino;
}

bool io_same_path(const std::string& a, const std::string& b) {
  if (io_same_file(a, b)) return true;
  std::error_code ea, eb;
  namespace fs = std::filesystem;  // absolute first: a bare relative name has no existing prefix
  const fs::path ca = fs::weakly_canonical(fs::absolute(link_target(a), ea), ea);
  const fs::path cb = fs::weakly_canonical(fs::absolute(link_target(b), eb), eb);
  return !ea && !eb && ca == cb;
}

void io_check_output_path(const std::string& path, const char* what, const std::vector<NamedPath>& inputs) {
  if (path.empty()) throw Error(std::string(what) + ": empty path");
  if (io_is_dir(path)) throw Error(std::string(what) + " " + path + ": is a directory");
  struct stat st;
  const bool exists = ::stat(path.c_str(), &st) == 0;
  if (exists && (S_ISBLK(st.st_mode) || S_ISSOCK(st.st_mode)))
    throw Error(std::string(what) + " " + path +
                ": is a block device or a socket, not a file to write");
  for (const NamedPath& in : inputs)
    if (io_same_file(path, in.path))
      throw Error(std::string(what) + " " + path + ": is " + in.what + " (" + in.path +
                  "); writing there would replace an input: choose another file");
  if (exists && (S_ISCHR(st.st_mode) || S_ISFIFO(st.st_mode) || own_descriptor(path) >= 0))
    return;  // a stream or one of our descriptors, written in place
  const std::string dir = io_parent_dir(link_target(path));  // where the temporary goes
  if (!io_is_dir(dir)) throw Error(std::string(what) + " " + path + ": folder " + dir + " does not exist");
  if (::access(dir.c_str(), W_OK) != 0)
    throw Error(std::string(what) + " " + path + ": folder " + dir + " is not writable (" + std::strerror(errno) + ")");
}

bool io_is_dir(const std::string& path) {
  struct stat st;
  return ::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode);
}

std::vector<std::string_view> io_split_lines(std::string_view text) {
  std::vector<std::string_view> lines;
  std::size_t start = 0;
  while (start < text.size()) {
    std::size_t end = text.find('\n', start);
    if (end == std::string_view::npos) end = text.size();
    std::string_view line = text.substr(start, end - start);
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    lines.push_back(line);
    start = end + 1;
  }
  return lines;
}

std::vector<std::string_view> io_split_tokens(std::string_view line, bool commas) {
  std::vector<std::string_view> toks;
  std::size_t i = 0;
  auto is_sep = [commas](char c) {
    return c == ' ' || c == '\t' || c == '\r' || c == '\n' || c == '\v' || c == '\f' ||
           (commas && c == ',');
  };
  while (i < line.size()) {
    while (i < line.size() && is_sep(line[i])) ++i;
    std::size_t j = i;
    while (j < line.size() && !is_sep(line[j])) ++j;
    if (j > i) toks.push_back(line.substr(i, j - i));
    i = j;
  }
  return toks;
}

std::string io_shell_quote(const std::string& s) {
  if (!s.empty() && s.find_first_not_of("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789-_./=:,+") == std::string::npos)
    return s;
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string io_command_line(const std::vector<std::string>& argv) {
  std::string s;
  for (const std::string& a : argv) s += (s.empty() ? "" : " ") + io_shell_quote(a);
  return s;
}

std::string io_command_line(int argc, char** argv) { return io_command_line(std::vector<std::string>(argv, argv + argc)); }

std::string io_excerpt(std::string_view tok, std::size_t max) {
  static const char kHex[] = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < std::min(tok.size(), max); ++i) {
    const unsigned char c = static_cast<unsigned char>(tok[i]);
    if (c >= 0x20 && c < 0x7f) {
      out += static_cast<char>(c);
    } else {
      out += "\\x";
      out += kHex[c >> 4];
      out += kHex[c & 15];
    }
  }
  if (tok.size() > max) out += "...";
  return out;
}

bool io_parse_double(std::string_view tok, double* out) {
  if (tok.empty() || tok.size() > 64) return false;
  char buf[72];
  std::memcpy(buf, tok.data(), tok.size());
  buf[tok.size()] = '\0';
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(buf, &end);
  if (end != buf + tok.size()) return false;
  if (!std::isfinite(v)) return false;
  *out = v;
  return true;
}

bool io_parse_int64(std::string_view tok, long long* out) {
  if (!tok.empty() && tok.front() == '+') tok.remove_prefix(1);
  long long v = 0;
  auto [p, ec] = std::from_chars(tok.data(), tok.data() + tok.size(), v);
  if (ec != std::errc() || p != tok.data() + tok.size() || tok.empty()) return false;
  *out = v;
  return true;
}

double io_expect_double(std::string_view tok, const std::string& file, std::size_t line,
                        const char* what) {
  double v = 0;
  if (!io_parse_double(tok, &v))
    throw Error(file + ":" + std::to_string(line) + ": " + what + ": bad or non-finite number '" +
                io_excerpt(tok, 40) + "'");
  return v;
}

long long io_expect_int(std::string_view tok, const std::string& file, std::size_t line,
                        const char* what) {
  long long v = 0;
  if (!io_parse_int64(tok, &v))
    throw Error(file + ":" + std::to_string(line) + ": " + what + ": bad integer '" +
                io_excerpt(tok, 40) + "'");
  return v;
}

}  // namespace cotreg
