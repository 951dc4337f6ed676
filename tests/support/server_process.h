#pragma once
// Runs the real cairn-server binary as a child process on a free loopback
// port (the server binds port 0 and reports the port through a file) with
// its store in a fresh temporary directory.
#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

namespace cairn::testing {

// A loopback port free at the time of the call (bound, read, closed), for
// servers that take a fixed second port (health_listen, metrics_listen).
int FreeLoopbackPort();

// A plain HTTP/1.0 GET of 127.0.0.1:port; the body, or empty on failure
// (the server's /metrics).
std::string HttpGet(int port, const std::string& path);

class ServerProcess {
 public:
  // Starts the server and waits until it reported its port; `extra` flags
  // are appended to the command line. An empty `store` puts a fresh store
  // in the temporary directory; a given one is kept (restart tests).
  explicit ServerProcess(std::vector<std::string> extra = {}, std::string store = {});
  ~ServerProcess();  // SIGTERM, wait; SIGKILL if it does not stop in time
  ServerProcess(const ServerProcess&) = delete;
  ServerProcess& operator=(const ServerProcess&) = delete;

  bool started() const { return port_ > 0; }
  const std::string& error() const { return error_; }
  std::string target() const { return "127.0.0.1:" + std::to_string(port_); }
  const std::filesystem::path& dir() const { return dir_; }
  // SIGKILL, as a crash: nothing is flushed or closed.
  void Kill();
  // What the server logged so far (its stderr goes to dir()/server.log).
  std::string Log() const;
  // Sends SIGTERM and returns the exit status (-1 if it had to be killed).
  int Stop(std::chrono::milliseconds timeout = std::chrono::milliseconds(15'000));

 private:
  std::filesystem::path dir_;
  pid_t pid_ = -1;
  int port_ = 0;
  std::string error_;
};

}  // namespace cairn::testing
