// Whole-file reads and atomic writes shared by every parser and writer.
#pragma once

#include <cstddef>
#include <string>
#include <string_view>
#include <vector>

namespace cotreg {

// Reads the whole file into a string; throws cotreg::Error naming the file on failure.
std::string io_read_file(const std::string& path);

// Writes `bytes` to `path` atomically: to `path.tmp.<pid>` first, fsync(2), then rename(2).
// Throws cotreg::Error naming the file and the cause (e.g. "No space left on device") on
// failure; the temporary is removed and an existing `path` keeps its old bytes. A symbolic link
// stays a link: its final target is the file replaced. The process's own descriptors
// (/dev/stdout, /dev/stderr, /dev/fd/N, /proc/self/fd/N) are written through the descriptor, at
// its offset, after std::cout and stdio are flushed; another character device or a FIFO
// (/dev/null, a named pipe) is written in place, as a stream (it has no old bytes to keep); a
// block device or a socket is refused.
void io_write_file_atomic(const std::string& path, std::string_view bytes);

// A file a command reads, named for messages: {"the source cloud", "a.ply"}.
struct NamedPath {
  std::string what, path;
};

// Throws cotreg::Error ("<what> <path>: ...") unless `path` can be written by
// io_write_file_atomic: its folder exists and is writable, `path` is not a directory, and it is
// not one of `inputs` (the same file by device and inode, so "./a.ply", "a.ply" and a link to it
// all count: root may replace a read-only input, and `--out SRC.ply` would put a pose where the
// cloud was), nor a block device or a socket. The folder checked is the one of a link's target.
// For a command to check its outputs before the work, not after.
void io_check_output_path(const std::string& path, const char* what, const std::vector<NamedPath>& inputs = {});

// The folder part of `path`: "." for a bare name, "/" for a file at the root.
std::string io_parent_dir(const std::string& path);

// True if both paths exist and name the same file (device and inode).
bool io_same_file(const std::string& a, const std::string& b);
// True if two outputs would be one file: io_same_file, or (before they exist) the same path
// once "." / ".." / links in their folders are resolved: "T.txt", "./T.txt", "/abs/T.txt".
bool io_same_path(const std::string& a, const std::string& b);

// An exclusive advisory lock (flock(2)) on DIR/.cotreg.lock, held while the object lives and
// released by the kernel if the process dies: two commands that append to and resume from one
// folder (train, eval --table, an experiment) cannot interleave their files. The lock file holds
// the holder's pid and `what`, for the refusal's message.
struct FolderLock {
  int fd = -1;
  FolderLock() = default;
  FolderLock(FolderLock&& o) noexcept : fd(o.fd) { o.fd = -1; }
  FolderLock& operator=(FolderLock&& o) noexcept;
  FolderLock(const FolderLock&) = delete;
  FolderLock& operator=(const FolderLock&) = delete;
  ~FolderLock();
};
// Takes the lock of `dir` (which must exist) or throws cotreg::Error "<dir>: in use by another
// cotreg process (pid P: <its what>); wait for it or choose another folder". On a filesystem
// without flock the returned object holds no lock (the command runs unguarded, as before).
FolderLock io_lock_folder(const std::string& dir, const std::string& what);

// True if `path` is an existing regular file / directory.
bool io_is_file(const std::string& path);
bool io_is_dir(const std::string& path);

// Splits text into lines (handles \n and \r\n). The views point into `text`: keep the string
// alive while they are used (`io_split_lines(io_read_file(p))` dangles after the statement).
std::vector<std::string_view> io_split_lines(std::string_view text);

// Splits a line on whitespace (and optionally on commas).
std::vector<std::string_view> io_split_tokens(std::string_view line, bool commas = false);

// A token of a file quoted in an error message: its first `max` bytes with every byte that is
// not printable ASCII as \xNN (a corrupted header holds binary), and "..." if it was longer.
std::string io_excerpt(std::string_view tok, std::size_t max);

// `s` as one word for a POSIX shell: unchanged when it has only [A-Za-z0-9-_./=:,+], else in
// single quotes (an embedded ' as '\''). io_command_line joins argv quoted that way, so the
// recorded command can be pasted back: `--ot-override '{"fine_ot": {"tau": 0.05}}'` stays one word.
std::string io_shell_quote(const std::string& s);
std::string io_command_line(const std::vector<std::string>& argv);
std::string io_command_line(int argc, char** argv);

// Parses a finite double / an integer from the whole token; false if it is not one.
bool io_parse_double(std::string_view tok, double* out);
bool io_parse_int64(std::string_view tok, long long* out);

// Parses a double from a token or throws "<file>:<line>: <what>: bad number '<tok>'".
double io_expect_double(std::string_view tok, const std::string& file, std::size_t line,
                        const char* what);
long long io_expect_int(std::string_view tok, const std::string& file, std::size_t line,
                        const char* what);

}  // namespace cotreg
