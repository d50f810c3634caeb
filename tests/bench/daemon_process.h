#pragma once

// A clearanced child process on an ephemeral loopback port, for the benchmarks that measure the
// daemon as clients see it (service, soak).

#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include "clearance/mapping/status.h"

extern char** environ;

namespace clearance::bench {

/// The clearanced beside the running program (the benchmarks' default --daemon).
inline std::string DaemonBesideThisProgram() {
  return (std::filesystem::read_symlink("/proc/self/exe").parent_path() / "clearanced").string();
}

class DaemonProcess {
 public:
  ~DaemonProcess() { Stop(); }
  /// Starts `path` with `extra` arguments and waits until it listens.
  Status Start(const std::string& path, const std::vector<std::string>& extra) {
    dir_ = std::filesystem::temp_directory_path() / ("clearance-bench-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir_);
    const std::string port_file = (dir_ / "port").string();
    std::vector<std::string> argv = {path,      "--listen",  "127.0.0.1:0",           "--port-file",
                                     port_file, "--map-dir", (dir_ / "maps").string()};
    argv.insert(argv.end(), extra.begin(), extra.end());
    std::vector<char*> raw;
    for (std::string& a : argv) raw.push_back(a.data());
    raw.push_back(nullptr);
    if (posix_spawn(&pid_, raw[0], nullptr, nullptr, raw.data(), environ) != 0) {
      return NotFound("cannot start " + path + " (build it, or pass --daemon PATH)");
    }
    for (int i = 0; i < 1000 && !std::filesystem::exists(port_file); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
      int status;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return Internal("clearanced exited at start-up");
      }
    }
    std::ifstream(port_file) >> port_;
    if (port_ == 0) return Internal("clearanced did not report its port");
    return Status::Ok();
  }
  /// SIGTERM, then waits; the exit status (−1 when it did not exit normally or was not running).
  int Stop() {
    if (pid_ <= 0) return -1;
    kill(pid_, SIGTERM);
    int status = 0;
    waitpid(pid_, &status, 0);
    pid_ = -1;
    std::error_code ec;
    std::filesystem::remove_all(dir_, ec);
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  /// Whether the process is still running (false once it died, whatever the cause).
  bool Alive() {
    if (pid_ <= 0) return false;
    int status;
    if (waitpid(pid_, &status, WNOHANG) == pid_) {
      pid_ = -1;
      return false;
    }
    return true;
  }
  /// Its resident set size, MiB (VmRSS; 0 when unknown).
  double RssMiB() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/status");
    for (std::string line; std::getline(in, line);) {
      if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;
    }
    return 0.0;
  }
  int port() const { return port_; }
  pid_t pid() const { return pid_; }

 private:
  std::filesystem::path dir_;
  pid_t pid_{-1};
  int port_{0};
};

}  // namespace clearance::bench
