// cairn-server --config: a YAML file sets keys named like the flags, flags
// given as well win, and an unknown key stops the server naming the key.
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <memory>

#include "client/cairn_client.h"
#include "support/server_process.h"

namespace cairn {
namespace {

namespace fs = std::filesystem;

class TempDir {
 public:
  TempDir() {
    std::string t = (fs::temp_directory_path() / "cairn-config-XXXXXX").string();
    path_ = mkdtemp(t.data()) ? fs::path(t) : fs::path();
  }
  ~TempDir() {
    std::error_code ec;
    if (!path_.empty()) fs::remove_all(path_, ec);
  }
  fs::path Write(const std::string& name, const std::string& text) const {
    std::ofstream(path_ / name) << text;
    return path_ / name;
  }
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// Runs the server binary with `args`, returns its exit status and output.
int RunServer(const std::string& args, std::string* output) {
  FILE* p = popen((std::string(CAIRN_SERVER_BIN) + " " + args + " 2>&1").c_str(), "r");
  if (!p) return -1;
  char buf[4096];
  size_t n;
  while ((n = fread(buf, 1, sizeof buf, p)) > 0) output->append(buf, n);
  const int status = pclose(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

TEST(ServerConfig, FileSetsKeysAndFlagsOverrideThem) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  // ServerProcess passes --listen, --store and --port-file itself: the file's
  // port_file points where no file can be written, so the server is only
  // found if the flag won. max_ids_per_request comes from the file alone;
  // max_region_radius_m from the file is overridden by a flag.
  const fs::path yaml = dir.Write("server.yaml",
                                  "# cairn-server test config\n"
                                  "listen: 127.0.0.1:0\n"
                                  "port_file: /nonexistent-dir/port\n"
                                  "max_ids_per_request: 3\n"
                                  "max_region_radius_m: 10\n"
                                  "log_level: info\n");
  testing::ServerProcess server({"--config", yaml.string(), "--max-region-radius-m", "50"});
  ASSERT_TRUE(server.started()) << server.error();
  client::ClientConfig cc;
  cc.target = server.target();
  auto owned = std::make_unique<client::Client>(cc);
  client::Client& client = *owned;
  ASSERT_TRUE(client.WaitConnected(std::chrono::seconds(10)));

  std::vector<v1::Submap> got;
  auto st = client.GetSubmaps({"a", "b", "c", "d"}, &got);
  EXPECT_EQ(st.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(st.error_message().find("limit of 3"), std::string::npos) << st.error_message();

  auto region = [&](double radius_m) {
    v1::GetRegionRequest req;
    req.mutable_circle()->set_radius_m(radius_m);
    std::vector<std::string> drop;
    std::vector<v1::Submap> fresh;
    return client.GetRegion(req, &drop, &fresh).error_code();
  };
  EXPECT_EQ(region(30), grpc::StatusCode::OK) << "the flag's 50 m should beat the file's 10 m";
  EXPECT_EQ(region(60), grpc::StatusCode::INVALID_ARGUMENT);
  owned.reset();  // an open channel would hold the server's shutdown for its grace period
  EXPECT_EQ(server.Stop(), 0);
}

TEST(ServerConfig, UnknownKeyIsAnErrorNamingIt) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  const fs::path yaml = dir.Write("bad.yaml", "listen: 127.0.0.1:0\nmax_mesage_bytes: 1048576\n");
  std::string out;
  EXPECT_EQ(RunServer("--config " + yaml.string() + " --store " + (dir.path() / "s.db").string(), &out), 2);
  EXPECT_NE(out.find("unknown key 'max_mesage_bytes'"), std::string::npos) << out;
  EXPECT_FALSE(fs::exists(dir.path() / "s.db")) << "the server must not start on a bad config";
}

TEST(ServerConfig, FileValuesAreCheckedLikeFlags) {
  TempDir dir;
  ASSERT_FALSE(dir.path().empty());
  std::string out;
  const fs::path small = dir.Write("small.yaml", "max_message_bytes: 5\n");
  EXPECT_EQ(RunServer("--config " + small.string(), &out), 2);
  EXPECT_NE(out.find("max-message-bytes"), std::string::npos) << out;
  out.clear();
  const fs::path list = dir.Write("list.yaml", "workers: [1, 2]\n");
  EXPECT_EQ(RunServer("--config " + list.string(), &out), 2);
  EXPECT_NE(out.find("'workers' must have a single value"), std::string::npos) << out;
  out.clear();
  EXPECT_EQ(RunServer("--config " + (dir.path() / "missing.yaml").string(), &out), 2);
  EXPECT_NE(out.find("missing.yaml"), std::string::npos) << out;
}

// The shipped example (deploy/config/cairn-server.yaml) is a config the
// server takes: every key known, every value in range.
TEST(ServerConfig, TheShippedExampleConfigStartsAServer) {
  testing::ServerProcess server({"--config", std::string(CAIRN_SOURCE_DIR) + "/deploy/config/cairn-server.yaml"});
  ASSERT_TRUE(server.started()) << server.error() << "\n" << server.Log();
  client::ClientConfig cc;
  cc.target = server.target();
  client::Client c(cc);
  ASSERT_TRUE(c.WaitConnected(std::chrono::seconds(10)));
  int status = -1;
  ASSERT_TRUE(c.HealthCheck("cairn.v1.MapService", &status).ok());
  EXPECT_EQ(status, 1);
}

}  // namespace
}  // namespace cairn
