#include "s2d/sim_harness/perception_eval.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <map>
#include <nlohmann/json.hpp>
#include <numbers>

#include "s2d/kernels/kernel_table.hpp"
#include "s2d/platform/arena.hpp"
#include "s2d/runtime/perception/box_refinement.hpp"
#include "s2d/runtime/perception/perception_model.hpp"
#include "s2d/runtime/safetensors.hpp"
#include "s2d/runtime/v2x/validation.hpp"
#include "s2d/sim_harness/suite.hpp"

namespace s2d::sim {
namespace {

namespace rp = runtime::perception;
namespace v2x = runtime::v2x;
using platform::unexpected;

constexpr std::uint32_t kEgoVisiblePoints = 20;
// OpenCOOD's communication range (comm_range: 70 m in its V2X configurations): agents
// farther from the ego do not collaborate.
constexpr double kCommunicationRangeM = 70.0;

// What a past frame of one agent leaves for a message sent later.
struct AgentSnapshot {
  int agent = -1;
  Pose2 reported_pose;
  double sensor_height = 0.0;
  std::vector<runtime::PointXYZI> points;
};
struct FrameSnapshot {
  std::uint64_t frame = 0;
  std::vector<AgentSnapshot> agents;
  [[nodiscard]] const AgentSnapshot* find(int agent) const noexcept {
    for (const AgentSnapshot& a : agents)
      if (a.agent == agent) return &a;
    return nullptr;
  }
};

v2x::Pose2D pose2d(const Pose2& p) noexcept { return {p.x, p.y, static_cast<float>(p.yaw), 0.0F}; }

// A dense H x W x C map owned by the evaluator.
struct Map {
  std::vector<float> data;
  int h = 0, w = 0, c = 0;
  Map() = default;
  Map(int rows, int cols, int channels)
      : data(static_cast<std::size_t>(rows) * static_cast<std::size_t>(cols) * static_cast<std::size_t>(channels)),
        h(rows),
        w(cols),
        c(channels) {}
  [[nodiscard]] kernels::Hwc view() noexcept { return kernels::Hwc::contiguous(data.data(), {h, w, c}); }
  [[nodiscard]] kernels::ConstHwc view() const noexcept {
    return kernels::ConstHwc::contiguous(data.data(), {h, w, c});
  }
  void copy_from(kernels::ConstHwc m) noexcept {
    for (std::int64_t r = 0; r < h; ++r)
      for (std::int64_t col = 0; col < w; ++col)
        for (std::int64_t k = 0; k < c; ++k) data[static_cast<std::size_t>((r * w + col) * c + k)] = m(r, col, k);
  }
};

// One supporter's part of an evaluated frame: its message decoded and warped into the ego's grid.
struct SupporterSlot {
  Map features, confidence;           // the supporter's own F_j and Conf_j (its BSM's map)
  Map received, received_confidence;  // the ego's dense view of the messages, sender's grid
  Map warped_features, warped_confidence;
  Map request;  // the ego's R in the supporter's grid
  v2x::Pose2D pose;  // the supporter's reported pose at its sweep
  std::vector<std::uint32_t> cells;
  std::vector<std::int8_t> values;
  std::vector<float> scales;
  rp::SparseFeatures selection;
  std::vector<v2x::FeatureMessage> wire;
};

class Evaluator {
 public:
  static platform::Expected<std::unique_ptr<Evaluator>, InitError> create(const PerceptionEvalConfig& config) {
    auto weights = runtime::SafetensorsFile::open(config.weights_path);
    if (!weights) return unexpected(weights.error());
    const rp::PerceptionProfile& profile = rp::default_profile();
    auto arena = platform::Arena::create(rp::arena_bytes_for(profile));
    if (!arena) return unexpected(arena.error());
    std::unique_ptr<Evaluator> e(new Evaluator(config, std::move(*arena)));
    auto model =
        rp::PerceptionModel::create(profile, *weights, kernels::kernel_table(kernels::best_variant()), e->arena_);
    if (!model) return unexpected(model.error());
    e->model_.emplace(std::move(*model));
    return e;
  }

  // Agents' ids and sequences start again with every route's world.
  void start_route() {
    history_.clear();
    last_bytes_.clear();
    sequences_.clear();
    validator_.reset();
  }

  // Keeps the frame's sweeps for later messages and evaluates it when it is due.
  [[nodiscard]] platform::Expected<bool, InitError> on_frame(const FrameView& view) {
    if (!view.frame) return false;
    const SensedFrame& f = *view.frame;
    remember(f);
    if (f.frame % static_cast<std::uint64_t>(config_.every) != 0) return false;
    const AgentSweep* ego = f.sweep_of(view.scenario.ego);
    if (!ego) return false;
    if (auto ok = evaluate(view, *ego); !ok) return unexpected(ok.error());
    return true;
  }

  [[nodiscard]] std::uint64_t frames() const noexcept { return result_.frames; }
  void add_route(const std::string& name) {
    if (!result_.routes.empty()) result_.routes += ",";
    result_.routes += name;
  }
  [[nodiscard]] PerceptionEvalResult finish() const {
    PerceptionEvalResult out = result_;
    out.all = all_.result();
    out.ego_visible = ego_visible_.result();
    out.occluded = occluded_.result();
    out.with_hidden_found = with_hidden_found_.result();
    return out;
  }

 private:
  Evaluator(const PerceptionEvalConfig& config, platform::Arena arena)
      : config_(config), arena_(std::move(arena)), rng_(platform::Rng(config.seed).stream("perception_eval")) {
    const rp::PerceptionProfile& p = rp::default_profile();
    const int h = p.rows(), w = p.cols(), d = p.feature_channels;
    const auto cells = static_cast<std::size_t>(h) * static_cast<std::size_t>(w);
    ego_features_ = Map(h, w, d);
    ego_confidence_ = Map(h, w, 1);
    ego_request_ = Map(h, w, 1);
    scratch_.resize(cells);
    for (SupporterSlot& s : slots_) {
      s.features = Map(h, w, d);
      s.confidence = Map(h, w, 1);
      s.warped_features = Map(h, w, d);
      s.warped_confidence = Map(h, w, 1);
      s.request = Map(h, w, 1);
      s.cells.resize(cells);
      s.values.resize(cells * static_cast<std::size_t>(d));
      s.scales.resize(static_cast<std::size_t>(d));
      s.received = Map(h, w, d);
      s.received_confidence = Map(h, w, 1);
      s.selection = {s.cells, s.values, s.scales, 0, d};
      s.wire.resize(rp::messages_for(cells));
    }
    channel_.bandwidth_mhz = config.bandwidth_mhz;
    if (!config.dump_path.empty()) {
      dump_ = std::fopen(config.dump_path.c_str(), "w");
      if (dump_) std::fwrite(kDetectionLinesHeader.data(), 1, kDetectionLinesHeader.size(), dump_);
    }
  }

 public:
  ~Evaluator() {
    if (dump_) std::fclose(dump_);
  }
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;
  [[nodiscard]] bool dump_ok() const noexcept { return config_.dump_path.empty() || dump_ != nullptr; }

 private:
  void remember(const SensedFrame& f) {
    FrameSnapshot snap;
    snap.frame = f.frame;
    for (const AgentSweep& s : f.sweeps) snap.agents.push_back({s.agent, s.reported_pose, s.sensor_height, s.points});
    history_.push_back(std::move(snap));
    while (history_.size() > static_cast<std::size_t>(config_.max_delay_frames) + 1) history_.pop_front();
  }

  [[nodiscard]] const FrameSnapshot* frames_ago(std::uint64_t now, std::uint64_t delay) const noexcept {
    if (delay > now) return nullptr;
    for (const FrameSnapshot& s : history_)
      if (s.frame == now - delay) return &s;
    return nullptr;
  }

  // Encodes and decodes one sweep; leaves features and confidence in the model's buffers.
  [[nodiscard]] platform::Expected<void, InitError> perceive(const std::vector<runtime::PointXYZI>& points,
                                                             double sensor_height) {
    const rp::PerceptionProfile& p = model_->profile();
    xyzi_.resize(points.size() * 4);
    for (std::size_t i = 0; i < points.size(); ++i) {
      xyzi_[4 * i] = points[i].x;
      xyzi_[4 * i + 1] = points[i].y;
      xyzi_[4 * i + 2] = points[i].z;
      xyzi_[4 * i + 3] = points[i].intensity;
    }
    rp::to_reference_height(xyzi_, static_cast<float>(sensor_height), p);
    if (auto s = model_->encode(xyzi_, points.size()); !s.is_ok())
      return unexpected(InitError{std::string("encode: ") + s.what()});
    if (auto s = model_->decode(model_->features()); !s.is_ok())
      return unexpected(InitError{std::string("decode: ") + s.what()});
    return {};
  }

  // The supporters of the frame: every other agent swept within communication range,
  // nearest first, at most kMaxAgents - 1 (the fusion kernel's limit).
  [[nodiscard]] std::vector<const AgentSweep*> supporters(const SensedFrame& f, const AgentSweep& ego) const {
    const auto dist = [&](const AgentSweep* s) {
      return std::hypot(s->true_pose.x - ego.true_pose.x, s->true_pose.y - ego.true_pose.y);
    };
    std::vector<const AgentSweep*> out;
    for (const AgentSweep& s : f.sweeps)
      if (s.agent != ego.agent && dist(&s) <= kCommunicationRangeM) out.push_back(&s);
    std::stable_sort(out.begin(), out.end(), [&](auto* a, auto* b) { return dist(a) < dist(b); });
    if (out.size() > static_cast<std::size_t>(kernels::kMaxAgents - 1)) out.resize(kernels::kMaxAgents - 1);
    return out;
  }

  [[nodiscard]] std::size_t full_message_bytes() const noexcept {
    const rp::PerceptionProfile& p = model_->profile();
    return v2x::feature_wire_bytes(static_cast<std::size_t>(p.rows() * p.cols()),
                                   static_cast<std::size_t>(p.feature_channels));
  }

  // Frames between the supporter's sweep and the ego's: the channel model's latency for the
  // bytes this supporter sent last time (what it will send is not known before it is chosen).
  std::uint64_t delay_frames(std::uint32_t supporter_id, double distance_m, std::size_t budget_bytes) {
    double tau = 0.0;
    if (config_.latency_ms) {
      tau = *config_.latency_ms;
    } else {
      const auto last = last_bytes_.find(supporter_id);
      const std::size_t bytes = last != last_bytes_.end()                     ? last->second
                                : config_.policy == FusionPolicy::kWhere2Comm ? budget_bytes
                                                                              : full_message_bytes();
      tau = v2x::sample_latency(channel_, {bytes, std::max(distance_m, 1.0)}, rng_).overall_ms;
    }
    result_.latency_ms_sum += tau;
    return static_cast<std::uint64_t>(std::lround(std::max(tau, 0.0) / 100.0));
  }

  [[nodiscard]] platform::Expected<void, InitError> evaluate(const FrameView& view, const AgentSweep& ego) {
    const SensedFrame& f = *view.frame;
    const kernels::KernelTable& k = kernels::kernel_table(kernels::best_variant());
    if (auto ok = perceive(ego.points, ego.sensor_height); !ok) return ok;
    ego_features_.copy_from(model_->features());
    ego_confidence_.copy_from(model_->confidence());
    detections_.assign(model_->detections().begin(), model_->detections().end());

    const std::vector<const AgentSweep*> helpers = supporters(f, ego);
    if (config_.policy != FusionPolicy::kNone && !helpers.empty()) {
      channel_.neighbours = static_cast<std::uint32_t>(helpers.size());
      const std::size_t budget = v2x::slot_byte_budget(channel_);
      if (auto s = rp::request_map(ego_confidence_.view(), ego_request_.view()); !s.is_ok()) {
        return unexpected(InitError{s.what()});
      }
      int fused = 0;
      for (const AgentSweep* helper : helpers) {
        const Agent& agent = view.scenario.world.agent(helper->agent);
        const double distance =
            std::hypot(helper->true_pose.x - ego.true_pose.x, helper->true_pose.y - ego.true_pose.y);
        const std::uint64_t delay = delay_frames(agent.track_id, distance, budget);
        const FrameSnapshot* past = frames_ago(f.frame, delay);
        const AgentSnapshot* sweep = past ? past->find(helper->agent) : nullptr;
        if (!sweep) {
          ++result_.late_messages;
          continue;
        }
        result_.delay_frames_sum += delay;
        SupporterSlot& slot = slots_[static_cast<std::size_t>(fused)];
        const Exchange exchange{agent.track_id, view.scenario.world.agent(view.scenario.ego).track_id, past->frame,
                                f.frame};
        auto received = send(*sweep, ego, exchange, budget, slot, k);
        if (!received) return unexpected(received.error());
        if (*received) ++fused;
      }
      if (fused > 0) {
        if (auto ok = fuse_and_decode(fused); !ok) return ok;
        if (config_.refine_boxes) {
          if (auto ok = refine(fused, pose2d(ego.reported_pose), k); !ok) return ok;
        }
      }
    }
    score(f, view, ego);
    return {};
  }

  struct Exchange {
    std::uint32_t sender = 0, requester = 0;
    std::uint64_t sweep_frame = 0, now_frame = 0;  // 0.1 s frames of the route
  };

  [[nodiscard]] static std::int64_t frame_ns(std::uint64_t frame) noexcept {
    return static_cast<std::int64_t>(frame) * 100'000'000;
  }

  // The ego's receive-side validator, made on the route's first message (the ego's id is
  // known from then on; start_route() drops it with the route's agents).
  [[nodiscard]] v2x::Validator& validator(std::uint32_t self_id) {
    if (!validator_) {
      const rp::PerceptionProfile& p = model_->profile();
      v2x::ValidatorParams params;
      params.self_id = self_id;
      params.grid_rows = static_cast<std::uint16_t>(p.rows());
      params.grid_cols = static_cast<std::uint16_t>(p.cols());
      params.channels = static_cast<std::uint16_t>(p.feature_channels);
      validator_.emplace(params);
    }
    return *validator_;
  }

  // The supporter's side (perceive, select, pack into feature messages) and the ego's
  // (validate, scatter, warp into its grid). False when nothing of it was accepted.
  [[nodiscard]] platform::Expected<bool, InitError> send(const AgentSnapshot& sweep, const AgentSweep& ego,
                                                         const Exchange& x, std::size_t budget, SupporterSlot& slot,
                                                         const kernels::KernelTable& k) {
    const rp::PerceptionProfile& p = model_->profile();
    if (auto ok = perceive(sweep.points, sweep.sensor_height); !ok) return unexpected(ok.error());
    slot.features.copy_from(model_->features());
    slot.confidence.copy_from(model_->confidence());
    const v2x::Pose2D ego_pose = pose2d(ego.reported_pose), helper_pose = pose2d(sweep.reported_pose);
    const bool selective = config_.policy == FusionPolicy::kWhere2Comm;
    if (selective) {
      k.affine_warp({ego_request_.view(), rp::warp_matrix(p, helper_pose, ego_pose), slot.request.view(), 0, p.rows()});
    }
    const std::size_t all_cells = static_cast<std::size_t>(p.rows() * p.cols());
    const rp::SelectionArgs args{slot.features.view(),
                                 slot.confidence.view(),
                                 selective ? kernels::ConstHwc(slot.request.view()) : kernels::ConstHwc{},
                                 config_.threshold,
                                 selective ? rp::cells_within_budget(budget, p.feature_channels) : all_cells,
                                 scratch_};
    if (auto s = rp::select_cells(args, slot.selection); !s.is_ok()) return unexpected(InitError{s.what()});
    std::uint32_t& sequence = sequences_[x.sender];
    const rp::MessageHeader header{x.sender,
                                   x.requester,
                                   sequence,
                                   frame_ns(x.sweep_frame),
                                   static_cast<std::uint16_t>(p.rows()),
                                   static_cast<std::uint16_t>(p.cols())};
    auto packed = rp::pack_messages(slot.selection, header, slot.wire);
    if (!packed) return unexpected(InitError{std::string("pack: ") + packed.error().what()});
    sequence += static_cast<std::uint32_t>(*packed);
    std::size_t bytes = 0;
    for (std::size_t m = 0; m < *packed; ++m) bytes += v2x::wire_bytes(slot.wire[m]);
    last_bytes_[x.sender] = bytes;
    ++result_.messages;
    result_.bytes += bytes;
    result_.cells_sent += slot.selection.count;
    result_.cells_offered += all_cells;

    rp::clear_received(slot.received.view(), slot.received_confidence.view());
    bool accepted = false;
    const platform::TimePoint now{std::chrono::nanoseconds(frame_ns(x.now_frame))};
    for (std::size_t m = 0; m < *packed; ++m) {
      if (!validator(x.requester).check(slot.wire[m], now).is_ok()) {
        ++result_.rejected_messages;
        continue;
      }
      if (auto s = rp::scatter_message(slot.wire[m], slot.confidence.view(), slot.received.view(),
                                       slot.received_confidence.view());
          !s.is_ok()) {
        return unexpected(InitError{s.what()});
      }
      accepted = true;
    }
    if (!accepted) return false;
    slot.pose = helper_pose;
    const auto to_ego = rp::warp_matrix(p, ego_pose, helper_pose);
    k.affine_warp({slot.received.view(), to_ego, slot.warped_features.view(), 0, p.rows()});
    k.affine_warp({slot.received_confidence.view(), to_ego, slot.warped_confidence.view(), 0, p.rows()});
    return true;
  }

  [[nodiscard]] platform::Expected<void, InitError> fuse_and_decode(int supporters) {
    std::array<kernels::ConstHwc, kernels::kMaxAgents> features{}, confidence{};
    features[0] = ego_features_.view();
    for (int j = 0; j < supporters; ++j) {
      features[static_cast<std::size_t>(j + 1)] = slots_[static_cast<std::size_t>(j)].warped_features.view();
      confidence[static_cast<std::size_t>(j + 1)] = slots_[static_cast<std::size_t>(j)].warped_confidence.view();
    }
    const std::size_t n = static_cast<std::size_t>(supporters) + 1;
    const rp::FusionInputs inputs{static_cast<int>(n), std::span(features).first(n), std::span(confidence).first(n)};
    const bool max = config_.policy == FusionPolicy::kMax;
    const platform::Status fused = max ? model_->fuse_max(inputs) : model_->fuse_attention(inputs);
    if (!fused.is_ok()) return unexpected(InitError{std::string("fusion: ") + fused.what()});
    if (auto s = max ? model_->decode(model_->fused()) : model_->decode_fused(); !s.is_ok())
      return unexpected(InitError{std::string("decode: ") + s.what()});
    detections_.assign(model_->detections().begin(), model_->detections().end());
    return {};
  }

  [[nodiscard]] platform::Expected<void, InitError> refine(int supporters, const v2x::Pose2D& ego_pose,
                                                          const kernels::KernelTable& k) {
    std::array<rp::ReceivedView, kernels::kMaxAgents - 1> views{};
    for (int j = 0; j < supporters; ++j) {
      const SupporterSlot& slot = slots_[static_cast<std::size_t>(j)];
      views[static_cast<std::size_t>(j)] = {slot.received.view(), slot.warped_confidence.view(), slot.pose};
    }
    kept_.resize(detections_.size());
    const rp::RefineArgs args{detections_, ego_confidence_.view(), ego_pose,
                              std::span(views).first(static_cast<std::size_t>(supporters)), kept_};
    auto refined = rp::refine_boxes(*model_, k, args);
    if (!refined) return unexpected(InitError{std::string("refine: ") + refined.error().what()});
    detections_.resize(refined->count);
    result_.refined_boxes += refined->refined;
    return {};
  }

  // The frame's detections and a perfect one on every hidden box, ranked above them all (a
  // score no sigmoid reaches): the ceiling tally's input.
  std::span<const kernels::Detection> with_every_hidden_box(std::span<const kernels::Detection> hidden) {
    ceiling_detections_.assign(detections_.begin(), detections_.end());
    for (kernels::Detection box : hidden) {
      box.score = 2.0F;
      ceiling_detections_.push_back(box);
    }
    return ceiling_detections_;
  }

  // Ground truth in the ego's true sensor frame, split by who sees it, then into the
  // tallies.
  void score(const SensedFrame& f, const FrameView& view, const AgentSweep& ego) {
    const rp::PerceptionProfile& p = model_->profile();
    const OcclusionRule occlusion;  // the harness's definition: ego < 5 points, a supporter >= 20
    std::vector<kernels::Detection> seen, unseen, ego_seen, ego_unseen, hidden, not_hidden;
    for (std::size_t j = 0; j < f.objects.size(); ++j) {
      const ObjectState& o = f.objects[j];
      if (o.agent && o.agent_index == view.scenario.ego) continue;
      const Vec2 c = ego.true_pose.to_local(o.box.pose.position());
      const kernels::PillarGrid& g = p.grid;
      const bool inside = c.x >= static_cast<double>(g.x_min) && c.x < static_cast<double>(g.x_max) &&
                          c.y >= static_cast<double>(g.y_min) && c.y < static_cast<double>(g.y_max);
      if (!inside) continue;
      kernels::Detection box;
      box.x = static_cast<float>(c.x);
      box.y = static_cast<float>(c.y);
      box.z = static_cast<float>(o.box.z_base + 0.5 * o.box.height - static_cast<double>(p.sensor_height_m));
      box.length = static_cast<float>(o.box.length);
      box.width = static_cast<float>(o.box.width);
      box.height = static_cast<float>(o.box.height);
      box.yaw = static_cast<float>(std::remainder(o.box.pose.yaw - ego.true_pose.yaw, 2.0 * std::numbers::pi));
      box.cls = static_cast<std::int32_t>(o.cls);
      std::uint32_t hits = 0, others = 0;
      for (const AgentSweep& s : f.sweeps) {
        hits = std::max(hits, s.object_hits[j]);
        if (s.agent != ego.agent) others = std::max(others, s.object_hits[j]);
      }
      const std::uint32_t own = ego.object_hits[j];
      (hits >= 1 ? seen : unseen).push_back(box);
      (own >= kEgoVisiblePoints ? ego_seen : ego_unseen).push_back(box);
      (occlusion.occluded(own, others) ? hidden : not_hidden).push_back(box);
    }
    all_.add_frame(detections_, seen, unseen);
    ego_visible_.add_frame(detections_, ego_seen, ego_unseen);
    occluded_.add_frame(detections_, hidden, not_hidden);
    with_hidden_found_.add_frame(with_every_hidden_box(hidden), seen, unseen);
    if (dump_) {
      dump_line_.clear();
      write_detection_lines(dump_line_, result_.frames, detections_, seen, unseen);
      std::fputs(dump_line_.c_str(), dump_);
    }
    ++result_.frames;
  }

  PerceptionEvalConfig config_;
  platform::Arena arena_;
  std::optional<rp::PerceptionModel> model_;
  platform::Rng rng_;
  v2x::ChannelParams channel_;
  std::deque<FrameSnapshot> history_;
  std::map<std::uint32_t, std::size_t> last_bytes_;
  std::map<std::uint32_t, std::uint32_t> sequences_;
  std::optional<v2x::Validator> validator_;
  std::vector<float> xyzi_;
  Map ego_features_, ego_confidence_, ego_request_;
  std::array<SupporterSlot, kernels::kMaxAgents - 1> slots_;
  std::vector<rp::ScoredCell> scratch_;
  std::vector<kernels::Detection> detections_, ceiling_detections_;
  std::vector<std::int32_t> kept_;
  std::FILE* dump_ = nullptr;
  std::string dump_line_;
  PerceptionEvalResult result_;
  DetectionEvaluator all_, ego_visible_, occluded_, with_hidden_found_;
};

}  // namespace

std::string_view to_string(FusionPolicy policy) noexcept {
  switch (policy) {
    case FusionPolicy::kNone:
      return "none";
    case FusionPolicy::kMax:
      return "max";
    case FusionPolicy::kWhere2Comm:
      return "where2comm";
    case FusionPolicy::kFull:
      return "full";
  }
  return "none";
}

std::optional<FusionPolicy> fusion_policy_by_name(std::string_view name) noexcept {
  for (FusionPolicy p : {FusionPolicy::kNone, FusionPolicy::kMax, FusionPolicy::kWhere2Comm, FusionPolicy::kFull})
    if (to_string(p) == name) return p;
  return std::nullopt;
}

platform::Expected<PerceptionEvalResult, InitError> evaluate_perception(std::shared_ptr<const Town> town,
                                                                        const PerceptionEvalConfig& config,
                                                                        const EvalProgress& progress) {
  if (config.frames == 0 || config.every < 1 || config.max_delay_frames < 0) {
    return unexpected(InitError{"perception eval: frames and every must be at least 1"});
  }
  auto made = Evaluator::create(config);
  if (!made) return unexpected(made.error());
  Evaluator& e = **made;
  if (!e.dump_ok()) return unexpected(InitError{"perception eval: cannot write " + config.dump_path});
  RunOptions options;
  options.world.localisation = config.pose_noise;
  options.world.sensing.every_n_frames = 1;  // history for latency: a sweep every 0.1 s frame
  const std::vector<RouteSpec> suite = route_suite(*town, config.seed);
  const auto start = std::chrono::steady_clock::now();
  std::string problem;
  // Every route of the sequence gives frames, so this bound only stops a broken one.
  const std::size_t max_routes = 4 * suite.size() + static_cast<std::size_t>(config.frames);
  for (std::size_t k = 0; e.frames() < config.frames && problem.empty(); ++k) {
    if (k >= max_routes) {
      problem = "the routes gave fewer evaluated frames than asked for";
      break;
    }
    const RouteSpec spec = route_in_sequence(*town, config.scenario, config.seed, suite, k);
    const std::uint64_t before = e.frames();
    options.max_sim_s = static_cast<double>(config.frames - before + 1) * 0.1 * config.every;
    e.start_route();
    const auto observer = [&](const FrameView& view) {
      if (e.frames() >= config.frames || !problem.empty()) return;
      auto done = e.on_frame(view);
      if (!done) {
        problem = spec.name + ": " + done.error().message;
      } else if (*done && progress) {
        progress(e.frames(), config.frames, spec.name);
      }
    };
    auto outcome = run_route(town, spec, options, observer);
    if (!outcome) problem = outcome.error().message;
    if (e.frames() > before) e.add_route(spec.name);
  }
  if (!problem.empty()) return unexpected(InitError{"perception eval: " + problem});
  PerceptionEvalResult out = e.finish();
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return out;
}

namespace {

nlohmann::ordered_json ap_by_class(const DetectionEvalResult& r) {
  nlohmann::ordered_json ap = nlohmann::ordered_json::object();
  for (std::size_t c = 0; c < kDetectionClassCount; ++c) {
    nlohmann::ordered_json per_iou = nlohmann::ordered_json::object();
    const ClassAp& cls = r.classes[c];
    for (std::size_t i = 0; i < kApIouCount; ++i) {
      char key[8];
      std::snprintf(key, sizeof key, "%.1f", r.iou_thresholds[i]);
      per_iou[key] = cls.present ? nlohmann::ordered_json(cls.ap[i]) : nlohmann::ordered_json(nullptr);
    }
    per_iou["composite"] = cls.present ? nlohmann::ordered_json(cls.composite) : nlohmann::ordered_json(nullptr);
    per_iou["ground_truths"] = r.counts[c].ground_truths;
    per_iou["detections"] = r.counts[c].detections;
    ap[std::string(detection_class_name(static_cast<std::int32_t>(c)))] = per_iou;
  }
  return ap;
}

nlohmann::ordered_json merged_json(const DetectionEvalResult& r) {
  nlohmann::ordered_json m = nlohmann::ordered_json::object();
  for (std::size_t i = 0; i < kApIouCount; ++i) {
    char key[8];
    std::snprintf(key, sizeof key, "%.1f", r.iou_thresholds[i]);
    m[key] = r.merged.present ? nlohmann::ordered_json(r.merged.ap[i]) : nlohmann::ordered_json(nullptr);
  }
  return m;
}

}  // namespace

std::string perception_eval_json(const PerceptionEvalResult& r, const PerceptionEvalConfig& config) {
  const double bytes = r.bytes_per_frame();
  nlohmann::ordered_json j;
  j["policy"] = std::string(to_string(config.policy));
  j["composite_ap"] =
      r.all.merged.present ? nlohmann::ordered_json(r.all.merged.composite) : nlohmann::ordered_json(nullptr);
  j["ap"] = ap_by_class(r.all);
  j["class_merge"] = merged_json(r.all);
  j["bytes_per_frame"] = bytes;
  j["log2_bytes"] = bytes > 0.0 ? nlohmann::ordered_json(std::log2(bytes)) : nlohmann::ordered_json(nullptr);
  j["cells_share"] = r.cells_share();
  j["frames"] = r.frames;
  j["ego_visible_20"] = {
      {"composite_ap", r.ego_visible.merged.present ? nlohmann::ordered_json(r.ego_visible.merged.composite)
                                                    : nlohmann::ordered_json(nullptr)},
      {"ap", ap_by_class(r.ego_visible)}};
  // Detections of the boxes the ego sees match their (ignored) boxes and drop out: what is
  // left ranks the detections of hidden boxes against the false alarms.
  j["occluded"] = {{"composite_ap", r.occluded.merged.present ? nlohmann::ordered_json(r.occluded.merged.composite)
                                                              : nlohmann::ordered_json(nullptr)},
                   {"ap", ap_by_class(r.occluded)}};
  j["with_hidden_found"] = {
      {"composite_ap", r.with_hidden_found.merged.present ? nlohmann::ordered_json(r.with_hidden_found.merged.composite)
                                                          : nlohmann::ordered_json(nullptr)},
      {"ap", ap_by_class(r.with_hidden_found)}};
  j["messages"] = r.messages;
  j["refined_boxes"] = r.refined_boxes;
  j["late_messages"] = r.late_messages;
  j["rejected_messages"] = r.rejected_messages;
  j["mean_latency_ms"] =
      r.messages + r.late_messages ? r.latency_ms_sum / static_cast<double>(r.messages + r.late_messages) : 0.0;
  j["mean_delay_frames"] = r.messages ? static_cast<double>(r.delay_frames_sum) / static_cast<double>(r.messages) : 0.0;
  j["routes"] = r.routes;
  j["config"] = {{"seed", config.seed},
                 {"scenario", config.scenario ? std::string(to_string(*config.scenario)) : std::string("suite")},
                 {"every", config.every},
                 {"latency_ms", config.latency_ms ? nlohmann::ordered_json(*config.latency_ms)
                                                  : nlohmann::ordered_json("channel model (DSRC)")},
                 {"bandwidth_mhz", config.bandwidth_mhz},
                 {"pose_noise", {config.pose_noise.sigma_p_m, config.pose_noise.sigma_r_deg}},
                 {"threshold", config.threshold},
                 {"refine_boxes", config.refine_boxes},
                 {"weights", config.weights_path}};
  j["ground_truth"] =
      "boxes in the ego grid that some agent's LiDAR hits; unseen boxes ignored (ego_visible_20: boxes the ego hits "
      "with >= 20 points; occluded: boxes the ego hits with < 5 points and another agent with >= 20; "
      "with_hidden_found: all boxes, the detections with a perfect one added on every occluded box)";
  return j.dump(2);
}

}  // namespace s2d::sim
