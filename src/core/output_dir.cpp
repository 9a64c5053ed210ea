#include "core/output_dir.h"

#include <fcntl.h>
#include <signal.h>
#include <stdio.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <list>
#include <mutex>
#include <stdexcept>
#include <thread>

namespace fs = std::filesystem;

namespace cmx {
namespace {

[[noreturn]] void Fail(const std::string& path, const std::string& what) { throw std::runtime_error(path + ": " + what); }

// Test builds only (CMX_FAULT_INJECTION): CMX_FAULT_AT=<step> kills the process at that step,
// so the tests can check what a kill at that instant leaves behind.
void FaultPoint([[maybe_unused]] const char* step) {
#ifdef CMX_FAULT_INJECTION
  const char* at = std::getenv("CMX_FAULT_AT");
  if (at && std::strcmp(at, step) == 0) ::raise(SIGKILL);
#endif
}

bool ExchangeDisabled() {
#ifdef CMX_FAULT_INJECTION
  return std::getenv("CMX_FAULT_NO_EXCHANGE") != nullptr;
#else
  return false;
#endif
}

// Absolute, with symbolic links and ".." resolved as far as the path exists, no trailing "/".
fs::path Normalize(const std::string& p) {
  std::error_code ec;
  fs::path n = fs::weakly_canonical(fs::absolute(p), ec);
  if (ec) n = fs::absolute(p);  // e.g. a path under a regular file: the parent check reports it
  n = n.lexically_normal();
  if (n.filename().empty() && n.has_parent_path() && n != n.root_path()) n = n.parent_path();
  return n;
}

// True when `inner` is `outer` or lies below it.
bool IsWithin(const fs::path& inner, const fs::path& outer) {
  auto o = outer.begin(), i = inner.begin();
  for (; o != outer.end(); ++o, ++i)
    if (i == inner.end() || *i != *o) return false;
  return true;
}

bool ProcessAlive(long pid) { return pid > 0 && (::kill(static_cast<pid_t>(pid), 0) == 0 || errno == EPERM); }

// "<name>.tmp-<pid>" / "<name>.old-<pid>" -> pid, else -1.
long StagingPid(const std::string& entry, const std::string& name, const char* tag) {
  const std::string prefix = name + tag;
  if (entry.size() <= prefix.size() || entry.compare(0, prefix.size(), prefix) != 0) return -1;
  const std::string digits = entry.substr(prefix.size());
  if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) return -1;
  return std::stol(digits);
}

// The kind written in a folder's marker, or "" when it has none.
std::string MarkerKind(const fs::path& dir) {
  std::error_code ec;
  if (!fs::is_regular_file(dir / kOutputMarker, ec)) return "";
  std::ifstream in(dir / kOutputMarker);
  std::string kind;
  std::getline(in, kind);
  return kind.empty() ? "?" : kind;
}

// The output folders being staged by this process, for the interrupt cleanup.
struct LiveOutput {
  std::string staging, lock_file;
  bool committed = false;
};
std::mutex live_mutex;
std::list<LiveOutput> live;

int interrupt_pipe[2] = {-1, -1};

void OnSignal(int sig) {
  const unsigned char b = static_cast<unsigned char>(sig);
  [[maybe_unused]] const ssize_t n = ::write(interrupt_pipe[1], &b, 1);
}

void InterruptWatcher() {
  unsigned char sig = 0;
  while (::read(interrupt_pipe[0], &sig, 1) != 1)
    if (errno != EINTR) return;
  bool staged = false;
  {
    std::lock_guard<std::mutex> lock(live_mutex);
    for (const LiveOutput& o : live) {
      staged |= !o.committed;
      // The work goes on in the other threads meanwhile: a file it writes between the listing
      // and the removal of its folder leaves that folder behind, so remove until it is gone
      // (once the folder is, no write can bring it back).
      for (int attempt = 0; attempt < 200; ++attempt) {
        std::error_code ec;
        fs::remove_all(o.staging, ec);
        if (!fs::exists(o.staging, ec)) break;
        ::usleep(1000);
      }
      ::unlink(o.lock_file.c_str());
    }
    std::fprintf(stderr, "cmx: interrupted (%s)%s\n", ::strsignal(sig), staged ? ", nothing written" : "");
    std::fflush(stderr);
    ::_exit(128 + sig);
  }
}

}  // namespace

void InstallInterruptCleanup() {
  static std::once_flag once;
  std::call_once(once, [] {
    if (::pipe2(interrupt_pipe, O_CLOEXEC) != 0) return;
    struct sigaction sa {};
    sa.sa_handler = OnSignal;
    sigemptyset(&sa.sa_mask);
    sa.sa_flags = SA_RESTART;
    for (int s : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(s, &sa, nullptr);
    std::thread(InterruptWatcher).detach();
  });
}

StagedOutputDir::StagedOutputDir(const std::string& final_dir, const OutputSpec& spec) : kind_(spec.kind), force_(spec.force) {
  final_ = final_dir;
  while (final_.size() > 1 && final_.back() == '/') final_.pop_back();
  if (final_.empty()) throw std::runtime_error("the output folder path is empty");
  const fs::path target = Normalize(final_);
  // The path as named (a symbolic link there is what would be swapped).
  fs::path named = fs::absolute(final_).lexically_normal();
  if (named.filename().empty()) named = named.parent_path();
  if (IsWithin(Normalize("."), target))
    Fail(final_, "is the current folder or contains it; cmx never replaces that (name a new folder)");
  for (const std::string& in : spec.inputs) {
    if (in.empty()) continue;
    const fs::path p = Normalize(in);
    if (p == target) Fail(final_, "is the input " + in + "; name another output folder");
    if (IsWithin(p, target)) Fail(final_, "contains the input " + in + "; name another output folder");
    const bool hosted = std::find(spec.hosts.begin(), spec.hosts.end(), in) != spec.hosts.end();
    if (!hosted && IsWithin(target, p)) Fail(final_, "lies inside the input " + in + "; name a folder outside it");
  }
  const fs::path parent = named.parent_path();
  parent_ = parent.string();
  const std::string name = named.filename().string();
  std::error_code ec;
  // The parents this command creates are removed again when it fails.
  for (fs::path p = parent; !p.empty() && !fs::exists(fs::symlink_status(p, ec)); p = p.parent_path()) {
    created_top_ = p.string();
    if (p == p.root_path()) break;
  }
  fs::create_directories(parent, ec);
  if (ec || !fs::is_directory(parent)) {
    RemoveCreatedParents();
    Fail(final_, "cannot create its parent folder " + parent.string() + ": " + (ec ? ec.message() : "not a folder"));
  }

  // The lock: flock on a file beside the target. The inode check makes the unlink on release
  // safe against a writer that opened the file just before it was removed.
  lock_file_ = (parent / ("." + name + ".lock")).string();
  for (;;) {
    lock_fd_ = ::open(lock_file_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
    if (lock_fd_ < 0) {
      const std::string why = std::strerror(errno);
      RemoveCreatedParents();
      Fail(final_, "cannot create the lock file " + lock_file_ + ": " + why);
    }
    if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
      char buf[32] = {};
      [[maybe_unused]] const ssize_t n = ::pread(lock_fd_, buf, sizeof buf - 1, 0);
      ::close(lock_fd_);
      lock_fd_ = -1;
      Fail(final_, std::string("another cmx process (pid ") + (buf[0] ? std::to_string(std::atol(buf)) : "unknown") +
                       ") is writing this output; wait for it to finish or stop it");
    }
    struct stat a {}, b {};
    if (::fstat(lock_fd_, &a) == 0 && ::stat(lock_file_.c_str(), &b) == 0 && a.st_ino == b.st_ino && a.st_dev == b.st_dev) break;
    ::close(lock_fd_);
  }
  // The pid is only shown to a refused writer: the lock holds even if this write fails.
  const std::string pid_text = std::to_string(::getpid()) + "\n";
  [[maybe_unused]] const bool noted =
      ::ftruncate(lock_fd_, 0) == 0 && ::pwrite(lock_fd_, pid_text.data(), pid_text.size(), 0) > 0;

  try {
    // Leftovers of killed writers into this path (they carry the marker): a folder moved aside
    // during a swap without RENAME_EXCHANGE is the only copy when the target is missing.
    for (const fs::directory_entry& e : fs::directory_iterator(parent, ec)) {
      const std::string entry = e.path().filename().string();
      for (const char* tag : {".tmp-", ".old-"}) {
        const long pid = StagingPid(entry, name, tag);
        if (pid < 0 || ProcessAlive(pid) || MarkerKind(e.path()).empty()) continue;
        std::error_code ec2;
        if (std::strcmp(tag, ".old-") == 0 && !fs::exists(fs::symlink_status(named, ec2))) {
          fs::rename(e.path(), named, ec2);
          if (!ec2) continue;
        }
        fs::remove_all(e.path(), ec2);
      }
    }

    const fs::file_status st = fs::symlink_status(named, ec);
    if (fs::exists(st)) {
      if (fs::is_symlink(st)) Fail(final_, "is a symbolic link; cmx replaces only folders it wrote (name the folder itself)");
      if (!fs::is_directory(st)) Fail(final_, "exists and is not a folder; cmx will not replace it");
      const std::string kind = MarkerKind(named);
      const bool empty = fs::is_empty(named, ec);
      if (!empty && kind != spec.kind && !spec.force) {
        if (kind.empty())
          Fail(final_, "exists and is not a cmx output (no " + std::string(kOutputMarker) +
                           " file in it); cmx will not replace it: name a new folder, empty it, or pass --force");
        Fail(final_, "holds a cmx " + kind + " output, not a " + spec.kind + " output; name another folder or pass --force");
      }
    }

    staging_ = final_ + ".tmp-" + std::to_string(::getpid());
    fs::remove_all(staging_, ec);
    fs::create_directory(staging_, ec);
    if (ec) Fail(final_, "cannot create the output folder " + staging_ + ": " + ec.message());
    {
      std::ofstream marker(staging_ + "/" + kOutputMarker);
      marker << spec.kind << "\n";
      marker.close();
      if (!marker) Fail(staging_ + "/" + kOutputMarker, "write failed");
    }
  } catch (...) {
    std::error_code ec2;
    if (!staging_.empty()) fs::remove_all(staging_, ec2);
    ::unlink(lock_file_.c_str());
    ::close(lock_fd_);
    RemoveCreatedParents();
    throw;
  }
  std::lock_guard<std::mutex> lock(live_mutex);
  live.push_back({staging_, lock_file_, false});
}

StagedOutputDir::~StagedOutputDir() {
  std::error_code ec;
  if (!committed_ && !keep_staging_) fs::remove_all(staging_, ec);
  {
    std::lock_guard<std::mutex> lock(live_mutex);
    live.remove_if([&](const LiveOutput& o) { return o.staging == staging_; });
  }
  ::unlink(lock_file_.c_str());
  ::close(lock_fd_);
  if (!committed_ && !keep_staging_) RemoveCreatedParents();
}

void StagedOutputDir::RemoveCreatedParents() const {
  if (created_top_.empty()) return;
  std::error_code ec;
  // Deepest first, each only when empty.
  for (fs::path p = parent_; !p.empty() && IsWithin(p, created_top_); p = p.parent_path())
    if (!fs::remove(p, ec)) break;
}

void StagedOutputDir::Commit() {
  if (committed_) throw std::logic_error(final_ + ": output committed twice");
  std::string old;  // where the previous output is after the swap
  {
    std::lock_guard<std::mutex> lock(live_mutex);
    FaultPoint("before-swap");
    std::error_code ec;
    const bool replace = fs::exists(fs::symlink_status(final_, ec));
    // Someone else may have put files there while this command ran.
    if (replace && !force_ && MarkerKind(final_) != kind_ && !fs::is_empty(final_, ec)) {
      keep_staging_ = true;
      Fail(final_, "was filled by another program while cmx ran; the finished output is kept in " + staging_);
    }
    int rc = -1;
    if (!ExchangeDisabled())
      rc = ::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, final_.c_str(), replace ? RENAME_EXCHANGE : RENAME_NOREPLACE);
    if (rc == 0) {
      if (replace) old = staging_;
    } else if (ExchangeDisabled() || errno == EINVAL || errno == ENOSYS) {
      // A file system without renameat2: the old output goes aside first (the next writer
      // into this path restores it if a kill comes before the new one is in place).
      if (replace) {
        old = final_ + ".old-" + std::to_string(::getpid());
        fs::rename(final_, old, ec);
        if (ec) Fail(final_, "cannot move the previous output aside: " + ec.message());
        FaultPoint("aside");
      }
      fs::rename(staging_, final_, ec);
      if (ec) {
        std::error_code ec2;
        if (replace) fs::rename(old, final_, ec2);
        keep_staging_ = true;
        Fail(final_, "cannot move the finished output into place (it is kept in " + staging_ + "): " + ec.message());
      }
    } else {
      Fail(final_, "cannot move the finished output into place: " + std::string(std::strerror(errno)));
    }
    committed_ = true;
    for (LiveOutput& o : live)
      if (o.staging == staging_) o.committed = true, o.staging = old;
  }
  FaultPoint("swapped");
  std::error_code ec;
  if (!old.empty()) fs::remove_all(old, ec);
}

}  // namespace cmx
