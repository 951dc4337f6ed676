// What operators see, from the real server: the Prometheus /metrics
// endpoint (counts, latency and stage histograms, gauges) checked by
// `promtool check metrics` and scraped by a real Prometheus on loopback,
// and JSON logs where every line parses.
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "api/convert.h"
#include "client/cairn_client.h"
#include "io/text.h"
#include "support/server_process.h"
#include "support/synthetic.h"

namespace cairn {
namespace {

namespace fs = std::filesystem;
using testing::At;
using testing::Street;
using testing::WireSubmap;

bool Have(const char* tool) {
  return std::system((std::string("command -v ") + tool + " > /dev/null 2>&1").c_str()) == 0;
}

bool Required() {
  const char* v = std::getenv("CAIRN_REQUIRE_DATA");
  return v && std::string(v) == "1";
}

class OperationsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    metrics_port_ = ::cairn::testing::FreeLoopbackPort();
    server_ = std::make_unique<::cairn::testing::ServerProcess>(std::vector<std::string>{
        "--metrics-listen", "127.0.0.1:" + std::to_string(metrics_port_), "--log-format", "json"});
    ASSERT_TRUE(server_->started()) << server_->error() << server_->Log();
    client::ClientConfig cc;
    cc.target = server_->target();
    client_ = std::make_unique<client::Client>(cc);
    ASSERT_TRUE(client_->CreateSession("ops", "ops", "sim").ok());
    std::vector<v1::Submap> submaps;
    for (int i = 0; i < 3; ++i)
      submaps.push_back(WireSubmap("ops/" + std::to_string(i), "ops", Street(2000, 60 + i), At(40.0 * i, 0, 0)));
    ASSERT_TRUE(client_->IngestSubmaps(submaps).ok());
    ASSERT_TRUE(client_->CommitSession("ops").ok());
    v1::Scan q;
    *q.mutable_cloud() = api::RawCloud(Street(2000, 61));
    v1::LocalizationResult r;
    ASSERT_TRUE(client_->QueryPlace(q, &r).ok());
    EXPECT_EQ(client_->CommitSession("no-such-session").error_code(), grpc::StatusCode::NOT_FOUND);
  }
  int metrics_port_ = 0;
  std::unique_ptr<::cairn::testing::ServerProcess> server_;
  std::unique_ptr<client::Client> client_;
};

TEST_F(OperationsTest, MetricsCountCallsStagesAndStateAndPassPromtool) {
  const std::string text = ::cairn::testing::HttpGet(metrics_port_, "/metrics");
  ASSERT_FALSE(text.empty()) << "GET /metrics failed";
  for (const char* want : {"cairn_calls_total{method=\"QueryPlace\",code=\"OK\"} 1",
                           "cairn_calls_total{method=\"CommitSession\",code=\"OK\"} 1",
                           "cairn_calls_total{method=\"CommitSession\",code=\"NOT_FOUND\"} 1",
                           "cairn_call_seconds_bucket{method=\"QueryPlace\",le=\"+Inf\"} 1",
                           "cairn_query_stage_seconds_count{stage=\"retrieval\"} 1",
                           "cairn_query_stage_seconds_count{stage=\"verification\"} 1", "cairn_ingest_submaps_total 3",
                           "cairn_indexed_submaps 3", "cairn_open_streams 0", "cairn_store_read_only 0",
                           "cairn_store_queue_jobs 0", "cairn_index_age_seconds "})
    EXPECT_NE(text.find(want), std::string::npos) << want << "\n" << text;
  if (!Have("promtool")) {
    if (Required()) FAIL() << "promtool is not installed (apt-get install prometheus)";
    GTEST_SKIP() << "promtool is not installed (apt-get install prometheus)";
  }
  const fs::path file = server_->dir() / "metrics.txt";
  std::ofstream(file) << text;
  const std::string cmd =
      "promtool check metrics < " + file.string() + " > " + (server_->dir() / "promtool.txt").string() + " 2>&1";
  const int rc = std::system(cmd.c_str());
  const std::string report = ReadFileBytes((server_->dir() / "promtool.txt").string()).value();
  EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) == 0) << report;
}

TEST_F(OperationsTest, ARealPrometheusScrapesTheServer) {
  if (!Have("prometheus")) {
    if (Required()) FAIL() << "prometheus is not installed (apt-get install prometheus)";
    GTEST_SKIP() << "prometheus is not installed (apt-get install prometheus)";
  }
  const fs::path dir = server_->dir() / "prometheus";
  fs::create_directories(dir / "data");
  std::ofstream(dir / "prometheus.yml") << "global:\n  scrape_interval: 1s\nscrape_configs:\n  - job_name: cairn\n"
                                           "    static_configs:\n      - targets: ['127.0.0.1:"
                                        << metrics_port_ << "']\n";
  const int web = ::cairn::testing::FreeLoopbackPort();
  const pid_t pid = fork();
  if (pid == 0) {
    const std::string log = (dir / "log").string();
    freopen(log.c_str(), "w", stderr);
    freopen(log.c_str(), "a", stdout);
    execlp("prometheus", "prometheus", ("--config.file=" + (dir / "prometheus.yml").string()).c_str(),
           ("--storage.tsdb.path=" + (dir / "data").string()).c_str(),
           ("--web.listen-address=127.0.0.1:" + std::to_string(web)).c_str(), static_cast<char*>(nullptr));
    _exit(127);
  }
  ASSERT_GT(pid, 0);
  std::string answer;
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (std::chrono::steady_clock::now() < until) {
    answer = ::cairn::testing::HttpGet(web, "/api/v1/query?query=cairn_indexed_submaps");
    if (answer.find("\"3\"") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
  }
  kill(pid, SIGTERM);
  int status = 0;
  waitpid(pid, &status, 0);
  ASSERT_NE(answer.find("\"3\""), std::string::npos) << "Prometheus never saw cairn_indexed_submaps 3: " << answer;
  auto parsed = nlohmann::json::parse(answer);
  EXPECT_EQ(parsed["status"], "success");
  EXPECT_EQ(parsed["data"]["result"][0]["metric"]["job"], "cairn");
}

TEST_F(OperationsTest, EveryJsonLogLineParsesAndCallsCarryTheirFields) {
  server_->Stop();
  std::istringstream log(server_->Log());
  std::string line;
  int lines = 0, calls = 0;
  bool saw_error = false;
  while (std::getline(log, line)) {
    if (line.empty()) continue;
    ++lines;
    nlohmann::json j;
    ASSERT_NO_THROW(j = nlohmann::json::parse(line)) << line;
    ASSERT_TRUE(j.contains("time") && j.contains("level")) << line;
    if (!j.contains("call")) {
      EXPECT_TRUE(j.contains("msg")) << line;
      continue;
    }
    ++calls;
    EXPECT_TRUE(j["peer"].is_string()) << line;
    EXPECT_TRUE(j["caller"].is_string()) << line;  // empty: no credentials configured
    EXPECT_EQ(j["role"], "none") << line;
    EXPECT_TRUE(j["status"].is_string()) << line;
    EXPECT_TRUE(j["ms"].is_number()) << line;
    if (j["call"] == "CommitSession" && j["status"] == "NOT_FOUND") {
      saw_error = true;
      EXPECT_TRUE(j["error"].is_string()) << line;
    }
    if (j["call"] == "IngestSubmapsAcked") {
      EXPECT_EQ(j["stored"], 3) << line;
    }
  }
  EXPECT_GE(calls, 5);
  EXPECT_GT(lines, calls) << "start-up events are JSON too";
  EXPECT_TRUE(saw_error);
}

}  // namespace
}  // namespace cairn
