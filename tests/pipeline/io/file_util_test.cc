#include "pipeline/io/file_util.h"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>
#include <sys/un.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <thread>

#include "common/check.h"
#include "tests/error_message.h"
#include "tests/file_size_limit.h"
#include "tests/temp_dir.h"

namespace cotreg {
namespace {

// What a reader of a FIFO gets until the writer closes it.
std::string read_stream(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

std::string error_of(const std::string& path) {
  return test::error_message([&] { io_check_output_path(path, "--out"); });
}

TEST(FileUtil, ExcerptEscapesNonPrintableBytesAndMarksACut) {
  EXPECT_EQ(io_excerpt("vertex", 40), "vertex");
  EXPECT_EQ(io_excerpt(std::string("a\0b\n\x7f\xff", 6), 40), "a\\x00b\\x0a\\x7f\\xff");
  EXPECT_EQ(io_excerpt("0123456789", 4), "0123...");
  EXPECT_EQ(io_excerpt("0123", 4), "0123");
  EXPECT_EQ(io_excerpt("", 4), "");
}

TEST(FileUtil, OutputPathCheckAcceptsWritableFoldersAndNamesWhatIsWrong) {
  const test::TempDir dir("file_util_out");
  EXPECT_EQ(error_of(dir.file("T.txt")), "");
  io_write_file_atomic(dir.file("T.txt"), "x");
  EXPECT_EQ(error_of(dir.file("T.txt")), "");  // an existing file is replaced atomically
  EXPECT_NE(error_of(dir.file("no/such/T.txt")).find("folder " + dir.file("no/such") + " does not exist"),
            std::string::npos);
  EXPECT_NE(error_of(dir.path).find(dir.path + ": is a directory"), std::string::npos);
  EXPECT_NE(error_of("").find("empty path"), std::string::npos);
  EXPECT_EQ(error_of("relative_name_in_cwd.txt"), "");  // "." is the folder
  EXPECT_EQ(io_parent_dir("relative_name_in_cwd.txt"), ".");
  EXPECT_EQ(io_parent_dir("/at_the_root.txt"), "/");
  EXPECT_EQ(io_parent_dir("a/b/c.txt"), "a/b");
  if (::geteuid() != 0) {  // root writes anywhere: the permission case only means something for users
    std::filesystem::create_directories(dir.file("ro"));
    ::chmod(dir.file("ro").c_str(), 0555);
    EXPECT_NE(error_of(dir.file("ro/T.txt")).find("is not writable"), std::string::npos);
    ::chmod(dir.file("ro").c_str(), 0755);
  }
}

// An output that is one of the command's inputs is refused whatever name reaches it: the same
// path, a "./" spelling, a symbolic or a hard link. Other files, and inputs that do not exist
// yet, pass.
TEST(FileUtil, OutputPathCheckRefusesAnInputUnderAnyName) {
  const test::TempDir dir("file_util_inputs");
  io_write_file_atomic(dir.file("a.ply"), "cloud");
  std::filesystem::create_symlink(dir.file("a.ply"), dir.file("sym.ply"));
  std::filesystem::create_hard_link(dir.file("a.ply"), dir.file("hard.ply"));
  const std::vector<NamedPath> inputs = {{"the target cloud", dir.file("t.ply")}, {"the source cloud", dir.file("a.ply")}};
  const auto error = [&](const std::string& out) {
    return test::error_message([&] { io_check_output_path(out, "--out", inputs); });
  };
  const std::string tail = ": is the source cloud (" + dir.file("a.ply") + "); writing there would replace an input: choose another file";
  EXPECT_EQ(error(dir.file("a.ply")), "--out " + dir.file("a.ply") + tail);
  EXPECT_EQ(error(dir.path + "/./a.ply"), "--out " + dir.path + "/./a.ply" + tail);
  EXPECT_EQ(error(dir.file("sym.ply")), "--out " + dir.file("sym.ply") + tail);
  EXPECT_EQ(error(dir.file("hard.ply")), "--out " + dir.file("hard.ply") + tail);
  EXPECT_EQ(error(dir.file("T.txt")), "");  // a new file
  EXPECT_EQ(error(dir.file("t.ply")), "");  // names a missing input: nothing to replace
  EXPECT_TRUE(io_same_file(dir.file("a.ply"), dir.file("hard.ply")));
  EXPECT_FALSE(io_same_file(dir.file("a.ply"), dir.file("t.ply")));
  EXPECT_EQ(io_read_file(dir.file("a.ply")), "cloud");
}

// The new bytes go to a temporary that is renamed over the target: a second name (hard link) of
// the old file keeps the old bytes, as any reader holding the old file does.
TEST(FileUtil, AtomicWriteReplacesTheNameNotTheOldFilesBytes) {
  const test::TempDir dir("file_util_atomic");
  io_write_file_atomic(dir.file("T.txt"), "old");
  std::filesystem::create_hard_link(dir.file("T.txt"), dir.file("other.txt"));
  io_write_file_atomic(dir.file("T.txt"), "new bytes");
  EXPECT_EQ(io_read_file(dir.file("T.txt")), "new bytes");
  EXPECT_EQ(io_read_file(dir.file("other.txt")), "old");
  std::size_t files = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir.path)) files += e.is_regular_file();
  EXPECT_EQ(files, 2u);  // no temporary left
}

// A symbolic link stays a link (relative, chained or dangling): its final target gets the bytes.
TEST(FileUtil, AWriteThroughALinkReplacesItsTargetAndKeepsTheLink) {
  const test::TempDir dir("file_util_link");
  namespace fs = std::filesystem;
  io_write_file_atomic(dir.file("real.txt"), "old");
  fs::create_symlink("real.txt", dir.file("link.txt"));
  fs::create_symlink(dir.file("link.txt"), dir.file("chain.txt"));
  fs::create_directories(dir.file("sub"));
  fs::create_symlink("sub/new.txt", dir.file("dangling.txt"));
  io_write_file_atomic(dir.file("link.txt"), "via the link");
  EXPECT_TRUE(fs::is_symlink(dir.file("link.txt")));
  EXPECT_EQ(io_read_file(dir.file("real.txt")), "via the link");
  io_write_file_atomic(dir.file("chain.txt"), "via the chain");
  EXPECT_TRUE(fs::is_symlink(dir.file("chain.txt")));
  EXPECT_TRUE(fs::is_symlink(dir.file("link.txt")));
  EXPECT_EQ(io_read_file(dir.file("real.txt")), "via the chain");
  io_write_file_atomic(dir.file("dangling.txt"), "made");
  EXPECT_TRUE(fs::is_symlink(dir.file("dangling.txt")));
  EXPECT_EQ(io_read_file(dir.file("sub/new.txt")), "made");
  // The output check looks at the folder the temporary goes to: the target's.
  fs::create_symlink(dir.file("no/such/folder/x.txt"), dir.file("nowhere.txt"));
  const std::string msg = error_of(dir.file("nowhere.txt"));
  EXPECT_NE(msg.find("folder " + dir.file("no/such/folder") + " does not exist"), std::string::npos)
      << msg;
}

// Two outputs are one file under any spelling, also before either exists (a text comparison let
// `--out T.txt --save-corr ./T.txt` write the .npy over the pose).
TEST(FileUtil, SamePathSeesThroughSpellingsAndLinksBeforeTheFileExists) {
  const test::TempDir dir("file_util_same_path");
  std::filesystem::create_directories(dir.file("sub"));
  std::filesystem::create_symlink(dir.file("sub"), dir.file("alias"));
  EXPECT_TRUE(io_same_path(dir.file("T.txt"), dir.file("./T.txt")));
  EXPECT_TRUE(io_same_path(dir.file("sub/T.txt"), dir.file("alias/T.txt")));
  EXPECT_TRUE(io_same_path(dir.file("sub/../T.txt"), dir.file("T.txt")));
  EXPECT_FALSE(io_same_path(dir.file("T.txt"), dir.file("U.txt")));
  const std::string cwd = std::filesystem::current_path().string();
  std::filesystem::current_path(dir.path);
  const bool bare = io_same_path("T.txt", "./T.txt"),
             abs = io_same_path("T.txt", dir.file("T.txt"));
  std::filesystem::current_path(cwd);
  EXPECT_TRUE(bare);
  EXPECT_TRUE(abs);
  EXPECT_FALSE(std::filesystem::exists(dir.file("T.txt")));
}

// A stream (a pipe as /proc/self/fd/N, as /dev/stdout is; a FIFO; a character device) is written
// in place: renaming over it would leave a regular file where /dev/null was. A socket is refused.
TEST(FileUtil, AStreamIsWrittenInPlaceAndASocketIsRefused) {
  const test::TempDir dir("file_util_stream");
  int fds[2];
  ASSERT_EQ(::pipe(fds), 0);
  const std::string fd_path = "/proc/self/fd/" + std::to_string(fds[1]);
  io_check_output_path(fd_path, "--out");
  io_write_file_atomic(fd_path, "down the pipe");
  ::close(fds[1]);
  char buf[64] = {};
  EXPECT_EQ(::read(fds[0], buf, sizeof buf), 13);
  EXPECT_EQ(std::string(buf), "down the pipe");
  ::close(fds[0]);

  // Our own descriptor on a regular file (`--out /dev/stdout > log`): written at its offset, after
  // what came before, into the same file; reopening the name would start at 0, renaming over it
  // would unlink the file the descriptor holds.
  const int log = ::open(dir.file("log").c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  ASSERT_GE(log, 0);
  ASSERT_EQ(::write(log, "report\n", 7), 7);
  struct stat before;
  ASSERT_EQ(::stat(dir.file("log").c_str(), &before), 0);
  const std::string log_path = "/proc/self/fd/" + std::to_string(log);
  io_check_output_path(log_path, "--out");
  io_write_file_atomic(log_path, "pose\n");
  ::close(log);
  EXPECT_EQ(io_read_file(dir.file("log")), "report\npose\n");
  struct stat after;
  ASSERT_EQ(::stat(dir.file("log").c_str(), &after), 0);
  EXPECT_EQ(after.st_ino, before.st_ino);

  const std::string fifo = dir.file("fifo");
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  std::string got;
  std::thread reader([&] { got = read_stream(fifo); });
  io_write_file_atomic(fifo, "into the fifo");
  reader.join();
  EXPECT_EQ(got, "into the fifo");
  struct stat st;
  ASSERT_EQ(::stat(fifo.c_str(), &st), 0);
  EXPECT_TRUE(S_ISFIFO(st.st_mode));

  const std::string null_copy = dir.file("null");  // a /dev/null of our own (needs root)
  if (::mknod(null_copy.c_str(), S_IFCHR | 0666, ::makedev(1, 3)) == 0) {
    io_write_file_atomic(null_copy, "gone");
    ASSERT_EQ(::stat(null_copy.c_str(), &st), 0);
    EXPECT_TRUE(S_ISCHR(st.st_mode));
  }

  const std::string sock_path = dir.file("sock");
  const int sock = ::socket(AF_UNIX, SOCK_STREAM, 0);
  ASSERT_GE(sock, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::snprintf(addr.sun_path, sizeof addr.sun_path, "%s", sock_path.c_str());
  ASSERT_EQ(::bind(sock, reinterpret_cast<const sockaddr*>(&addr), sizeof addr), 0);
  EXPECT_EQ(error_of(sock_path),
            "--out " + sock_path + ": is a block device or a socket, not a file to write");
  EXPECT_EQ(test::error_message([&] { io_write_file_atomic(sock_path, "x"); }),
            sock_path + ": is a block device or a socket, not a file to write");
  ::close(sock);
  ASSERT_EQ(::stat(sock_path.c_str(), &st), 0);
  EXPECT_TRUE(S_ISSOCK(st.st_mode));
}

// A rename that fails (the target is a folder) names the path and leaves no temporary behind.
TEST(FileUtil, AFailedRenameIsAnErrorAndLeavesNoTemporary) {
  const test::TempDir dir("file_util_rename");
  std::filesystem::create_directories(dir.file("T.txt/inside"));
  const std::string msg =
      test::error_message([&] { io_write_file_atomic(dir.file("T.txt"), "x"); });
  EXPECT_NE(msg.find(dir.file("T.txt") + ": cannot rename"), std::string::npos) << msg;
  for (const auto& e : std::filesystem::directory_iterator(dir.path))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
}

// A write that fails part-way (here the file-size limit: EFBIG, as a full disk gives ENOSPC) names
// the path and the cause, removes the temporary and leaves the old file's bytes under the name.
TEST(FileUtil, AFailedWriteNamesTheCauseAndKeepsTheOldFile) {
  const test::TempDir dir("file_util_full");
  io_write_file_atomic(dir.file("T.bin"), "old");
  // 1 MiB fails in fwrite itself; 1000 bytes fit stdio's buffer, so it is the flush that fails.
  const std::string big(1 << 20, 'x'), medium(1000, 'y');
  std::string to_existing, to_new, flushed, small_ok;
  {
    const test::FileSizeLimit limit(100);
    ASSERT_TRUE(limit.ok);
    to_existing = test::error_message([&] { io_write_file_atomic(dir.file("T.bin"), big); });
    to_new = test::error_message([&] { io_write_file_atomic(dir.file("new.bin"), big); });
    flushed = test::error_message([&] { io_write_file_atomic(dir.file("T.bin"), medium); });
    small_ok = test::error_message([&] { io_write_file_atomic(dir.file("small.bin"), "fits"); });
  }
  const std::string cause = std::string("write failed (") + std::strerror(EFBIG) + "); ";
  EXPECT_EQ(to_existing, dir.file("T.bin") + ": " + cause + "the existing file is unchanged");
  EXPECT_EQ(to_new, dir.file("new.bin") + ": " + cause + "no file written");
  EXPECT_EQ(flushed, dir.file("T.bin") + ": " + cause + "the existing file is unchanged");
  EXPECT_EQ(small_ok, "");
  EXPECT_EQ(io_read_file(dir.file("T.bin")), "old");
  EXPECT_EQ(io_read_file(dir.file("small.bin")), "fits");
  EXPECT_FALSE(io_is_file(dir.file("new.bin")));
  for (const auto& e : std::filesystem::directory_iterator(dir.path))
    EXPECT_EQ(e.path().filename().string().find(".tmp."), std::string::npos) << e.path();
}

// A folder's lock refuses a second holder (another open of the lock file, as another process
// makes) with the first one's pid and purpose, and is free again once the first is gone.
TEST(FileUtil, AFolderLockRefusesASecondHolderUntilReleased) {
  const test::TempDir dir("file_util_lock");
  std::filesystem::create_directories(dir.path);
  {
    FolderLock first = io_lock_folder(dir.path, "the first run");
    const std::string refused = test::error_message([&] { io_lock_folder(dir.path, "the second run"); });
    EXPECT_EQ(refused, dir.path + ": in use by another cotreg process (pid " + std::to_string(::getpid()) +
                           ": the first run); wait for it or choose another folder");
    const FolderLock moved = std::move(first);  // the lock travels with the object
    EXPECT_NE(test::error_message([&] { io_lock_folder(dir.path, "the third run"); }), "");
  }
  EXPECT_EQ(test::error_message([&] { io_lock_folder(dir.path, "after release"); }), "");
  EXPECT_NE(test::error_message([&] { io_lock_folder(dir.file("missing"), "no folder"); }).find("cannot create the lock file"),
            std::string::npos);
}

TEST(FileUtil, NumberParsersTakeWholeTokensOnly) {
  double d = 0;
  long long i = 0;
  EXPECT_TRUE(io_parse_double("-1.5e-3", &d));
  EXPECT_EQ(d, -1.5e-3);
  EXPECT_FALSE(io_parse_double("1.5abc", &d));
  EXPECT_FALSE(io_parse_double("1.5 ", &d));
  EXPECT_FALSE(io_parse_double("", &d));
  EXPECT_TRUE(io_parse_int64("-12", &i));
  EXPECT_EQ(i, -12);
  EXPECT_FALSE(io_parse_int64("12x", &i));
  EXPECT_FALSE(io_parse_int64("1.0", &i));
  EXPECT_FALSE(io_parse_int64("", &i));
}

// io_read_file returns the bytes or names the path and the problem: missing, a directory (was a
// bare std::length_error from sizing a string by a directory's "size"), an empty file reads as "".
TEST(FileUtil, ReadFileReturnsTheBytesOrNamesThePath) {
  const test::TempDir dir("file_util_read");
  io_write_file_atomic(dir.file("a.bin"), std::string("ab\0c", 4));
  EXPECT_EQ(io_read_file(dir.file("a.bin")), std::string("ab\0c", 4));
  io_write_file_atomic(dir.file("empty.bin"), "");
  EXPECT_EQ(io_read_file(dir.file("empty.bin")), "");
  auto error = [](const std::string& path) { return test::error_message([&] { io_read_file(path); }); };
  EXPECT_NE(error(dir.file("missing.bin")).find(dir.file("missing.bin") + ": cannot open"), std::string::npos);
  EXPECT_NE(error(dir.path).find(dir.path + ": is a directory"), std::string::npos);
  std::filesystem::create_directories(dir.file("cloud.ply"));  // a folder with a cloud's name
  EXPECT_NE(error(dir.file("cloud.ply")).find(dir.file("cloud.ply") + ": is a directory"), std::string::npos);
}

TEST(FileUtil, ShellQuoteKeepsPlainWordsAndQuotesTheRest) {
  EXPECT_EQ(io_shell_quote("--samples-list"), "--samples-list");
  EXPECT_EQ(io_shell_quote("/data/3dmatch/pairs.txt"), "/data/3dmatch/pairs.txt");
  EXPECT_EQ(io_shell_quote("5000,250"), "5000,250");
  EXPECT_EQ(io_shell_quote(""), "''");
  EXPECT_EQ(io_shell_quote("a b"), "'a b'");
  EXPECT_EQ(io_shell_quote("it's"), "'it'\\''s'");
  EXPECT_EQ(io_shell_quote("$HOME"), "'$HOME'");
  char a0[] = "cotreg", a1[] = "--ot-override", a2[] = R"({"fine_ot": {"tau": 0.05}})";
  char* argv[] = {a0, a1, a2};
  EXPECT_EQ(io_command_line(3, argv), R"(cotreg --ot-override '{"fine_ot": {"tau": 0.05}}')");
  EXPECT_EQ(io_command_line(std::vector<std::string>{}), "");
}

// The shell reads a recorded command line back into the same words.
TEST(FileUtil, CommandLineIsReadBackByTheShellAsTheSameWords) {
  const std::vector<std::string> words = {"printf", "%s|", "plain", "two words", "it's", "$HOME", "*", "", "a\"b\\c",
                                          R"({"coarse_ot": {"eps": 0.01}})", "semi;colon", "tab\there"};
  FILE* p = ::popen(io_command_line(words).c_str(), "r");
  ASSERT_NE(p, nullptr);
  std::string out;
  char buf[256];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, p)) > 0;) out.append(buf, n);
  ASSERT_EQ(::pclose(p), 0);
  std::string want;
  for (std::size_t k = 2; k < words.size(); ++k) want += words[k] + "|";
  EXPECT_EQ(out, want);
}

}  // namespace
}  // namespace cotreg
