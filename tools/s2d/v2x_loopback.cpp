// `s2d v2x loopback`: the DDS link between two processes on this machine, ping-pong. The
// ping process publishes a message, the peer process (this executable again, `s2d v2x
// echo`) publishes it back as soon as it is taken, and the ping process records
// half the round trip, as ddsperf does ((t_now - t_sent) / 2 in its pong handler), so that
// --vs-ddsperf compares like with like: same size, same Cyclone configuration, same run.

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "cli/arg_parser.hpp"
#include "s2d/drivers/v2x/dds_link.hpp"
#include "s2d/v2x_commands.hpp"

extern char** environ;

namespace s2d::tools {

namespace {

using drivers::v2x::DdsLinkConfig;
using drivers::v2x::DdsV2xLink;
using runtime::v2x::Bsm;
using runtime::v2x::FeatureMessage;
using Clock = std::chrono::steady_clock;

constexpr std::uint32_t kPingId = 1;
constexpr std::uint32_t kPongId = 2;
constexpr std::uint64_t kWarmup = 20;

std::size_t bsm_overhead() { return runtime::v2x::wire_bytes(Bsm{}); }
std::size_t max_bsm_bytes() { return bsm_overhead() + runtime::v2x::kMaxMapBytes; }

// A BSM of exactly `bytes` on the wire: the confidence map (raw, one row) takes the rest.
void size_bsm(Bsm& b, std::size_t bytes) {
  const auto n = static_cast<std::uint16_t>(bytes - bsm_overhead());
  b.confidence.rows = 1;
  b.confidence.cols = n;
  b.confidence.cell_m = 1.0F;
  b.confidence.encoding = runtime::v2x::MapEncoding::kRaw;
  b.confidence.size = n;
  for (std::size_t i = 0; i < n; ++i) b.confidence.bytes[i] = static_cast<std::uint8_t>(i * 31);
}

// A feature message of 64 channels whose wire size is at most `bytes`.
void size_features(FeatureMessage& m, std::size_t bytes) {
  m.channels = 64;
  std::size_t cells = 1;
  while (cells < runtime::v2x::kMaxFeatureCells && runtime::v2x::feature_wire_bytes(cells + 1, 64) <= bytes) ++cells;
  m.cell_count = static_cast<std::uint32_t>(cells);
  m.grid_rows = 192;
  m.grid_cols = 576;
  m.requester = kPongId;
  m.sender = kPingId;
  for (std::size_t c = 0; c < 64; ++c) m.scales[c] = 0.01F;
  for (std::size_t k = 0; k < cells; ++k) m.cell_indices[k] = static_cast<std::uint32_t>(k * 3);
  for (std::size_t i = 0; i < m.value_count(); ++i) m.values[i] = static_cast<std::int8_t>(i % 251 - 125);
}

DdsLinkConfig link_config(std::uint32_t id, std::uint32_t domain, const std::string& partition) {
  DdsLinkConfig c;
  c.self_id = id;
  c.domain_id = domain;
  c.partition = partition;
  return c;
}

struct Echo {
  std::unique_ptr<FeatureMessage> features = std::make_unique<FeatureMessage>();
  Bsm bsm;
};

double percentile(std::vector<double>& v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const auto i = static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5);
  return v[std::min(i, v.size() - 1)];
}

pid_t spawn(const std::vector<std::string>& args, int stdout_fd = -1) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  if (stdout_fd >= 0) posix_spawn_file_actions_adddup2(&actions, stdout_fd, STDOUT_FILENO);
  pid_t pid = -1;
  const int rc = posix_spawnp(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  return rc == 0 ? pid : -1;
}

int wait_exit(pid_t pid) {
  int status = 0;
  if (waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

struct Result {
  std::size_t bytes = 0;
  const char* kind = "";
  std::uint64_t sent = 0, received = 0;
  double p50 = 0, p99 = 0, max = 0, mean = 0, seconds = 0;
};

// One round trip of sequence `seq`; returns the half round trip in microseconds, or < 0 if
// the echo did not come back within the timeout.
double round_trip(DdsV2xLink& link, bool bsm_kind, Bsm& bsm, FeatureMessage& m, Echo& echo, std::uint32_t seq,
                  Clock::duration timeout) {
  const auto t0 = Clock::now();
  const bool sent = bsm_kind ? (bsm.sequence = seq, link.publish_bsm(bsm).is_ok())
                             : (m.sequence = seq, link.publish_features(m).is_ok());
  if (!sent) return -1.0;
  platform::TimePoint arrival{};
  while (Clock::now() - t0 < timeout) {
    link.wait_for_data(std::chrono::milliseconds(50));
    const bool got = bsm_kind ? link.poll_bsm(echo.bsm, arrival).is_ok() && echo.bsm.sequence == seq
                              : link.poll_features(*echo.features, arrival).is_ok() && echo.features->sequence == seq;
    if (got) return std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / 2.0;
  }
  return -1.0;
}

void run_ping(DdsV2xLink& link, std::size_t bytes, bool bsm_kind, std::uint64_t count, Result& r) {
  Bsm bsm;
  auto m = std::make_unique<FeatureMessage>();
  Echo echo;
  bsm.sender = kPingId;
  if (bsm_kind) {
    size_bsm(bsm, bytes);
    r.bytes = runtime::v2x::wire_bytes(bsm);
  } else {
    size_features(*m, bytes);
    r.bytes = runtime::v2x::wire_bytes(*m);
  }
  r.kind = bsm_kind ? "bsm" : "features";
  std::vector<double> half_rtt;
  half_rtt.reserve(count);
  const auto timeout = std::chrono::milliseconds(1000);
  for (std::uint64_t i = 0; i < kWarmup; ++i) (void)round_trip(link, bsm_kind, bsm, *m, echo, static_cast<std::uint32_t>(i), timeout);
  const auto start = Clock::now();
  for (std::uint64_t i = 0; i < count; ++i) {
    const double us = round_trip(link, bsm_kind, bsm, *m, echo, static_cast<std::uint32_t>(kWarmup + i), timeout);
    ++r.sent;
    if (us >= 0.0) half_rtt.push_back(us);
  }
  r.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  r.received = half_rtt.size();
  double sum = 0.0;
  for (double v : half_rtt) sum += v;
  r.mean = half_rtt.empty() ? 0.0 : sum / static_cast<double>(half_rtt.size());
  r.p50 = percentile(half_rtt, 0.50);
  r.p99 = percentile(half_rtt, 0.99);
  r.max = half_rtt.empty() ? 0.0 : half_rtt.back();
}

// ddsperf ping/pong at the same size and configuration; returns the count-weighted median
// of its per-second 50 % figures (microseconds), or < 0 when it produced none.
double run_ddsperf(std::uint32_t domain, std::size_t bytes, int seconds) {
  const std::string dur = std::to_string(seconds), dom = std::to_string(domain);
  const int null_fd = open("/dev/null", O_WRONLY);
  const pid_t pong = spawn({"ddsperf", "-D", std::to_string(seconds + 2), "-i", dom, "pong"}, null_fd);
  if (null_fd >= 0) close(null_fd);
  if (pong < 0) return -1.0;
  char path[] = "/tmp/s2d-ddsperf-XXXXXX";
  const int fd = mkstemp(path);
  const pid_t ping = fd >= 0 ? spawn({"ddsperf", "-D", dur, "-i", dom, "ping", "size", std::to_string(bytes)}, fd) : -1;
  if (ping >= 0) (void)wait_exit(ping);
  kill(pong, SIGTERM);
  (void)wait_exit(pong);
  std::vector<std::pair<double, double>> p50s;  // (p50 us, count)
  if (std::FILE* f = fd >= 0 ? std::fopen(path, "r") : nullptr) {
    char line[512];
    while (std::fgets(line, sizeof line, f)) {
      const char* at = std::strstr(line, " 50% ");
      const char* cnt = std::strstr(line, " cnt ");
      if (at == nullptr || cnt == nullptr || std::strstr(line, " size ") == nullptr) continue;
      p50s.emplace_back(std::strtod(at + 5, nullptr), std::strtod(cnt + 5, nullptr));
    }
    std::fclose(f);
  }
  if (fd >= 0) {
    close(fd);
    unlink(path);
  }
  if (p50s.size() > 1) p50s.erase(p50s.begin());  // the first second includes discovery
  if (p50s.empty()) return -1.0;
  std::sort(p50s.begin(), p50s.end());
  double total = 0.0, acc = 0.0;
  for (const auto& [v, n] : p50s) total += n;
  for (const auto& [v, n] : p50s) {
    acc += n;
    if (acc >= total / 2.0) return v;
  }
  return p50s.back().first;
}

std::size_t wire_size(std::size_t bytes, bool bsm_kind) {
  if (bsm_kind) return bytes;
  auto m = std::make_unique<FeatureMessage>();
  size_features(*m, bytes);
  return runtime::v2x::wire_bytes(*m);
}

// Our side: the echo process, our link, the ping-pong. 0, or the exit code.
int measure(const char* program, std::uint32_t domain, std::size_t bytes, bool bsm_kind, std::uint64_t count,
            Result& r) {
  const std::string partition = "s2d.loopback." + std::to_string(getpid());
  const pid_t peer = spawn({"/proc/self/exe", "v2x", "echo", "--domain", std::to_string(domain), "--partition", partition});
  if (peer < 0) {
    std::fprintf(stderr, "%s: cannot start the peer process\n", program);
    return 1;
  }
  int code = 0;
  platform::SteadyClock clock;
  {
    auto link = DdsV2xLink::create(link_config(kPingId, domain, partition), clock);
    if (!link) {
      std::fprintf(stderr, "%s\n", link.error().message.c_str());
      code = 1;
    } else if (!(*link)->wait_for_peers(1, std::chrono::seconds(10))) {
      std::fprintf(stderr, "%s: the peer process did not appear on DDS within 10 s\n", program);
      code = 1;
    } else {
      run_ping(**link, bytes, bsm_kind, count, r);
    }
  }
  kill(peer, SIGTERM);
  (void)wait_exit(peer);
  return code;
}

}  // namespace

int v2x_echo(int argc, const char* const* argv) {
  std::uint64_t domain = 0, idle_ms = 3000;
  std::string partition;
  ArgParser parser("s2d v2x echo",
                   "The echo side of s2d v2x loopback (started by it): publishes every BSM and feature\n"
                   "message it takes straight back, until nothing arrives for --idle-ms.");
  parser.integer("domain", "D", "DDS domain", &domain, 0, 230);
  parser.text("partition", "NAME", "DDS partition", &partition);
  parser.integer("idle-ms", "T", "exit after this long without a message (default 3000)", &idle_ms, 100, 600000);
  if (auto code = parser.parse(argc, argv)) return *code;
  platform::SteadyClock clock;
  auto link = DdsV2xLink::create(link_config(kPongId, static_cast<std::uint32_t>(domain), partition), clock);
  if (!link) {
    std::fprintf(stderr, "%s\n", link.error().message.c_str());
    return 1;
  }
  Echo echo;
  platform::TimePoint arrival{};
  auto last = Clock::now() + std::chrono::seconds(10);  // discovery first
  while (Clock::now() - last < std::chrono::milliseconds(idle_ms)) {
    (*link)->wait_for_data(std::chrono::milliseconds(50));
    if ((*link)->poll_bsm(echo.bsm, arrival).is_ok()) {
      echo.bsm.sender = kPongId;
      (void)(*link)->publish_bsm(echo.bsm);
      last = Clock::now();
    }
    if ((*link)->poll_features(*echo.features, arrival).is_ok()) {
      echo.features->sender = kPongId;
      echo.features->requester = kPingId;
      (void)(*link)->publish_features(*echo.features);
      last = Clock::now();
    }
  }
  return 0;
}

int v2x_loopback(int argc, const char* const* argv) {
  const char* program = "s2d v2x loopback";
  std::uint64_t bytes = 0, count = 1000;
  std::uint64_t domain = 1 + static_cast<std::uint64_t>(getpid()) % 200;
  std::string kind = "auto", json_path;
  bool vs_ddsperf = false;
  ArgParser parser(program,
                   "Runs a publisher and an echoing subscriber as two processes over Cyclone DDS on loopback\n"
                   "(this project's transport configuration and QoS) and prints the one-way latency (half the\n"
                   "round trip, as ddsperf reports it): p50 / p99 / max, loss and throughput. Messages up to\n"
                   "the largest BSM go as BSMs (best effort), larger ones as feature messages (reliable).");
  parser.integer("bytes", "N", "message size on the wire, required", &bytes, 1, 1ULL << 20);
  parser.integer("count", "K", "round trips to measure after 20 warm-up ones (default 1000)", &count, 1, 10'000'000);
  parser.choice("kind", {"auto", "bsm", "features"}, "message type (default auto: by size)", &kind);
  parser.integer("domain", "D", "DDS domain (default: from the process id, to keep runs apart)", &domain, 0, 230);
  parser.flag("vs-ddsperf", "also run Cyclone's ddsperf ping/pong at the same size and print the ratio", &vs_ddsperf);
  parser.text("json", "PATH", "write the figures as JSON ('-' for stdout)", &json_path);
  if (auto code = parser.parse(argc, argv)) return *code;
  if (bytes == 0) {
    std::fprintf(stderr, "%s: --bytes N is required (see %s --help)\n", program, program);
    return kExitUsage;
  }
  const bool bsm_kind = kind == "bsm" || (kind == "auto" && bytes <= max_bsm_bytes());
  if (bsm_kind && (bytes < bsm_overhead() || bytes > max_bsm_bytes())) {
    std::fprintf(stderr, "%s: --bytes: a BSM is %zu..%zu bytes\n", program, bsm_overhead(), max_bsm_bytes());
    return kExitUsage;
  }
  const std::size_t min_features = runtime::v2x::feature_wire_bytes(1, 64);
  const std::size_t max_features = runtime::v2x::feature_wire_bytes(runtime::v2x::kMaxFeatureCells, 64);
  if (!bsm_kind && (bytes < min_features || bytes > max_features)) {
    std::fprintf(stderr, "%s: --bytes: a feature message is %zu..%zu bytes\n", program, min_features, max_features);
    return kExitUsage;
  }
  // The same transport configuration for us, the peer and ddsperf.
  setenv("CYCLONEDDS_URI", drivers::v2x::cyclone_config_xml({}).c_str(), 1);
  const auto dom = static_cast<std::uint32_t>(domain);
  const std::size_t wire = wire_size(bytes, bsm_kind);
  // ddsperf before and after ours, averaged, so that a change of load on a shared machine
  // during the run does not fall on one side of the ratio only.
  const double ddsperf_before = vs_ddsperf ? run_ddsperf(dom, wire, 3) : 0.0;
  Result r;
  if (int code = measure(program, dom, bytes, bsm_kind, count, r)) return code;
  const double ddsperf_after = vs_ddsperf ? run_ddsperf(dom, wire, 3) : 0.0;
  if (vs_ddsperf && (ddsperf_before < 0.0 || ddsperf_after < 0.0)) {
    std::fprintf(stderr, "%s: ddsperf gave no latency figure (is cyclonedds-tools installed?)\n", program);
    return 1;
  }
  const double ddsperf_p50 = 0.5 * (ddsperf_before + ddsperf_after);
  const double loss = r.sent ? static_cast<double>(r.sent - r.received) / static_cast<double>(r.sent) : 0.0;
  const double mbit_s = r.seconds > 0 ? 2.0 * static_cast<double>(r.received * r.bytes) * 8e-6 / r.seconds : 0.0;
  std::FILE* out = json_path.empty() ? nullptr : json_path == "-" ? stdout : std::fopen(json_path.c_str(), "w");
  if (!json_path.empty() && out == nullptr) {
    std::fprintf(stderr, "%s: cannot write %s\n", program, json_path.c_str());
    return 1;
  }
  if (out == nullptr) {
    std::printf("%s, %zu B, %llu round trips: one-way p50 %.1f us, p99 %.1f us, max %.1f us; loss %.4f; %.1f Mbit/s\n",
                r.kind, r.bytes, static_cast<unsigned long long>(r.sent), r.p50, r.p99, r.max, loss, mbit_s);
    if (vs_ddsperf) std::printf("ddsperf p50 %.1f us at the same size: ratio %.2f\n", ddsperf_p50, r.p50 / ddsperf_p50);
    return 0;
  }
  std::fprintf(out,
               "{\"kind\": \"%s\", \"bytes\": %zu, \"count\": %llu, \"received\": %llu, \"p50_us\": %.3f, "
               "\"p99_us\": %.3f, \"max_us\": %.3f, \"mean_us\": %.3f, \"loss\": %.6f, \"throughput_mbit_s\": %.3f",
               r.kind, r.bytes, static_cast<unsigned long long>(r.sent), static_cast<unsigned long long>(r.received),
               r.p50, r.p99, r.max, r.mean, loss, mbit_s);
  if (vs_ddsperf) {
    std::fprintf(out, ", \"ddsperf_p50_us\": %.3f, \"ddsperf_p50_before_us\": %.3f, \"ddsperf_p50_after_us\": %.3f, "
                 "\"ratio_p50\": %.4f", ddsperf_p50, ddsperf_before, ddsperf_after, r.p50 / ddsperf_p50);
  }
  std::fprintf(out, "}\n");
  if (out != stdout) std::fclose(out);
  return 0;
}

}  // namespace s2d::tools
