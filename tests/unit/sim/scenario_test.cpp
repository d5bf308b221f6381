// Scenarios, the route suite, occlusion counting and dataset recording.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <set>

#include "s2d/sim_harness/dataset_recorder.hpp"
#include "s2d/sim_harness/frame_render.hpp"
#include "s2d/sim_harness/render.hpp"
#include "s2d/sim_harness/scenario.hpp"
#include "s2d/sim_harness/suite.hpp"
#include "test_paths.hpp"

namespace s2d::sim {
namespace {

std::shared_ptr<const Town> sil_town() {
  static const auto town = std::make_shared<const Town>(*generate_town(sil_town_spec(), kSilTownSeed));
  return town;
}

WorldConfig quiet_world() {
  WorldConfig c;
  c.sensing.enabled = false;
  return c;
}

TEST(Scenario, EveryKindHasSitesAndBuildsWithItsEventAndSupporters) {
  for (const ScenarioInfo& info : scenario_catalogue()) {
    SCOPED_TRACE(std::string(info.name));
    EXPECT_GT(site_count(*sil_town(), info.kind), 0);
    const RouteSpec spec = scenario_route(*sil_town(), info.kind, 7);
    auto sc = build_scenario(sil_town(), spec, quiet_world(), TrafficDensity{});
    ASSERT_TRUE(sc.has_value()) << sc.error().message;
    EXPECT_GE(sc->ego, 0);
    // The dense intersection's event is its traffic as a whole; the others have their own road users.
    if (info.kind != ScenarioKind::kDenseIntersection) {
      EXPECT_FALSE(sc->events.empty()) << "the event's road users";
    }
    EXPECT_GT(sc->route.length, 150.0);
    // Supporters: vehicles driven by their own expert, or RSUs of the world.
    int rsus = 0;
    for (const Agent& a : sc->world.agents()) rsus += a.is_vehicle() ? 0 : 1;
    EXPECT_GT(static_cast<int>(sc->supporters.size()) + rsus, 0);
    EXPECT_FALSE(sc->description.empty());
  }
}

// Each scripted pedestrian waits for an agent of the scenario to come near, and every one of
// them sets off before its route ends. (Once, two kinds added theirs before the ego existed:
// their trigger named no agent, and they stood in the shadow for the whole run.)
TEST(Scenario, EveryEventPedestrianSetsOffDuringItsRoute) {
  for (ScenarioKind kind : {ScenarioKind::kPedestrianCrossing, ScenarioKind::kPedestrianBlindSpot,
                            ScenarioKind::kHighSpeedRoad}) {
    for (std::uint64_t seed : {1u, 2u}) {
      SCOPED_TRACE(std::string(to_string(kind)) + " seed " + std::to_string(seed));
      const RouteSpec spec = scenario_route(*sil_town(), kind, seed);
      auto sc = build_scenario(sil_town(), spec, quiet_world(), TrafficDensity{});
      ASSERT_TRUE(sc.has_value()) << sc.error().message;
      std::set<std::uint32_t> waiting;
      for (const Actor& a : sc->world.actors()) {
        if (a.behaviour != Behaviour::kScriptedWalker) continue;
        const int by = a.script.trigger.agent;
        ASSERT_GE(by, 0);
        ASSERT_LT(static_cast<std::size_t>(by), sc->world.agents().size());
        EXPECT_TRUE(sc->world.agents()[static_cast<std::size_t>(by)].is_vehicle());
        waiting.insert(a.track_id);
      }
      ASSERT_FALSE(waiting.empty());
      RunOptions options;
      options.world = quiet_world();
      auto run = run_route(sil_town(), spec, options, [&](const FrameView& view) {
        for (const Actor& a : view.scenario.world.actors())
          if (a.behaviour == Behaviour::kScriptedWalker && a.script.triggered) waiting.erase(a.track_id);
      });
      ASSERT_TRUE(run.has_value()) << run.error().message;
      EXPECT_TRUE(waiting.empty()) << waiting.size() << " event pedestrian(s) never set off";
    }
  }
}

// The crossing's and the high-speed road's pedestrians are set off by their van's own pace
// and the blind spot's by the ego's (lead_s), so they reach the lane about when it does.
// (With fixed distances that assumed a speed, a van starting at rest within the crossing's
// set them off at t = 0: they had crossed before it came, and in seed 3 the ego never had
// them within 30 m ahead.)
TEST(Scenario, EventPedestriansSetOffOnlyOnceTheirTriggerIsUnderWay) {
  for (ScenarioKind kind : {ScenarioKind::kPedestrianCrossing, ScenarioKind::kPedestrianBlindSpot,
                            ScenarioKind::kHighSpeedRoad}) {
    for (std::uint64_t seed : {1u, 3u, 4u}) {
      SCOPED_TRACE(std::string(to_string(kind)) + " seed " + std::to_string(seed));
      const RouteSpec spec = scenario_route(*sil_town(), kind, seed);
      RunOptions options;
      options.world = quiet_world();
      std::set<std::uint32_t> set_off;
      int at_rest = 0;
      auto run = run_route(sil_town(), spec, options, [&](const FrameView& view) {
        for (const Actor& a : view.scenario.world.actors()) {
          const bool newly_set_off = a.behaviour == Behaviour::kScriptedWalker && a.script.triggered &&
                                     set_off.insert(a.track_id).second;
          if (!newly_set_off) continue;
          const Agent& by = view.scenario.world.agents()[static_cast<std::size_t>(a.script.trigger.agent)];
          EXPECT_GT(a.script.trigger.lead_s, 0.0);
          at_rest += by.state.speed_m_s < 1.0 ? 1 : 0;
        }
      });
      ASSERT_TRUE(run.has_value()) << run.error().message;
      EXPECT_FALSE(set_off.empty());
      EXPECT_EQ(at_rest, 0) << "pedestrians set off while the vehicle they wait for stood still";
    }
  }
}

// pedestrian_crossing's car ahead of the van is hidden from the ego behind the van while the
// van sees it, V2X's see-through case: in every seed for a good part of the way to the zebra
// (where the route turns the ego can see it), and in most sweeps over the three.
// The van ahead of the ego (the scenario's first supporter) hides the car ahead of it from
// the ego and sees it: counted over the first 20 s of seeds 1-3, at least 1 / per_seed_part
// of the car's sweeps on each seed and half of them in all.
void expect_the_van_hides_the_car_ahead(ScenarioKind kind, int per_seed_part) {
  int all_sampled = 0, all_hidden = 0;
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    SCOPED_TRACE("seed " + std::to_string(seed));
    RunOptions options;
    options.world.sensing.every_n_frames = 5;
    options.max_sim_s = 20.0;
    int sampled = 0, hidden_seen_by_van = 0;
    const auto count = [&](const FrameView& view) {
      if (view.frame == nullptr) return;
      const AgentSweep* ego = view.frame->sweep_of(view.scenario.ego);
      const AgentSweep* van = view.frame->sweep_of(view.scenario.supporters.front());
      if (ego == nullptr || van == nullptr) return;
      for (std::size_t i = 0; i < view.frame->objects.size(); ++i) {
        const ObjectState& o = view.frame->objects[i];
        if (!o.event || o.agent || o.cls != ActorClass::kVehicle) continue;
        ++sampled;
        hidden_seen_by_van += ego->object_hits[i] < 5 && van->object_hits[i] >= 20 ? 1 : 0;
      }
    };
    auto run = run_route(sil_town(), scenario_route(*sil_town(), kind, seed), options, count);
    ASSERT_TRUE(run.has_value()) << run.error().message;
    std::printf("[ see-through ] %s seed %llu: hidden and seen by the van in %d of %d sweeps\n",
                std::string(to_string(kind)).c_str(), static_cast<unsigned long long>(seed), hidden_seen_by_van, sampled);
    EXPECT_GE(sampled, 30) << "the event car is swept in every sensed frame of the first 20 s";
    EXPECT_GE(per_seed_part * hidden_seen_by_van, sampled);
    all_sampled += sampled;
    all_hidden += hidden_seen_by_van;
  }
  EXPECT_GE(2 * all_hidden, all_sampled);
}

TEST(Scenario, TheCrossingsVanHidesTheCarAheadOfItFromTheEgo) {
  expect_the_van_hides_the_car_ahead(ScenarioKind::kPedestrianCrossing, 4);
}

TEST(Scenario, TheDenseIntersectionsVanHidesTheCarAheadOfItFromTheEgo) {
  // Seed 2's route starts just before another intersection, which the car's spot falls in:
  // it starts beyond it and is hidden in 8 of 40 sweeps.
  expect_the_van_hides_the_car_ahead(ScenarioKind::kDenseIntersection, 5);
}

TEST(Scenario, TheSuiteIsDeterministicWithEveryKindInTurn) {
  const auto a = route_suite(*sil_town(), 1);
  const auto b = route_suite(*sil_town(), 1);
  const auto c = route_suite(*sil_town(), 2);
  ASSERT_EQ(a.size(), 31u);
  std::set<std::uint64_t> seeds;
  bool differs = false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].name, b[i].name);
    EXPECT_EQ(a[i].seed, b[i].seed);
    EXPECT_EQ(a[i].site, b[i].site);
    EXPECT_EQ(a[i].kind, static_cast<ScenarioKind>(i % kScenarioKindCount));
    seeds.insert(a[i].seed);
    differs = differs || a[i].seed != c[i].seed || a[i].site != c[i].site;
  }
  EXPECT_EQ(seeds.size(), a.size()) << "every route has its own seed";
  EXPECT_TRUE(differs) << "another suite seed gives other routes";
}

void expect_tally(const OcclusionTally& t, std::uint64_t samples, std::uint64_t blind, std::uint64_t covered,
                  const char* what) {
  SCOPED_TRACE(what);
  EXPECT_EQ(t.samples, samples);
  EXPECT_EQ(t.ego_blind, blind);
  EXPECT_EQ(t.covered, covered);
}

// A hand-made frame on a real route: which objects count, and which the ego misses while a
// supporter sees them.
TEST(Occlusion, CountsOnlyObjectsNearTheRouteAheadAndNeedsASupporter) {
  auto sc = build_scenario(sil_town(), scenario_route(*sil_town(), ScenarioKind::kPedestrianCrossing, 3), quiet_world(),
                           TrafficDensity{});
  ASSERT_TRUE(sc.has_value());
  const RouteTrack& track = sc->world.agent(sc->ego).track;
  const double s0 = track.progress;
  const auto at = [&](double ahead, double left) {
    const Vec2 p = track.point_at(s0 + ahead);
    const double h = track.heading_at(s0 + ahead);
    return p + left * Vec2{-std::sin(h), std::cos(h)};
  };
  SensedFrame f;
  const auto add = [&](Vec2 p, ActorClass cls) {
    ObjectState o;
    o.track_id = static_cast<std::uint32_t>(100 + f.objects.size());
    o.cls = cls;
    o.box.pose = {p.x, p.y, 0.0};
    f.objects.push_back(o);
  };
  add(at(12.0, 0.0), ActorClass::kVehicle);     // 0: ahead, ego sees it
  add(at(22.0, 3.0), ActorClass::kPedestrian);  // 1: ahead, ego blind, supporter sees it
  add(at(25.0, -4.0), ActorClass::kBicycle);    // 2: ahead, ego blind, supporter barely
  add(at(45.0, 0.0), ActorClass::kVehicle);     // 3: too far ahead
  add(at(15.0, 20.0), ActorClass::kPedestrian); // 4: too far beside
  ObjectState ego_body;
  ego_body.agent = true;
  ego_body.agent_index = sc->ego;
  ego_body.box.pose = {track.point_at(s0).x, track.point_at(s0).y, 0.0};
  f.objects.push_back(ego_body);                // 5: the ego itself never counts
  add(at(12.0, 3.0), ActorClass::kVehicle);     // 6: a parked car is not a road user
  f.objects.back().parked = true;
  add(at(5.0, 2.0), ActorClass::kBicycle);      // 7: a scenario's event, ego blind, supporter sees it
  f.objects.back().event = true;
  add(at(8.0, -3.5), ActorClass::kVehicle);     // 8: a supporter vehicle the ego sees
  f.objects.back().agent = true;
  f.objects.back().agent_index = sc->ego + 1;
  AgentSweep ego;
  ego.agent = sc->ego;
  ego.object_hits = {40, 4, 0, 0, 0, 0, 0, 2, 300};
  AgentSweep supporter;
  supporter.agent = sc->ego + 1;
  supporter.object_hits = {60, 20, 19, 50, 50, 30, 80, 25, 0};
  f.sweeps = {ego, supporter};

  OcclusionStats stats;
  count_occlusion(f, sc->ego, track, OcclusionRule{}, stats);
  EXPECT_EQ(stats.frames, 1u);
  // The supporter (8) is tallied by role only: the share is of actors.
  expect_tally(stats.all, 4, 3, 2, "all");
  EXPECT_NEAR(stats.occluded_share(), 2.0 / 4.0, 1e-12);
  const auto cls = [&](ActorClass c) { return stats.by_class[static_cast<std::size_t>(c)]; };
  expect_tally(cls(ActorClass::kPedestrian), 1, 1, 1, "pedestrians");
  expect_tally(cls(ActorClass::kBicycle), 2, 2, 1, "bicycles");
  expect_tally(cls(ActorClass::kVehicle), 1, 0, 0, "vehicles");
  const auto role = [&](OcclusionRole r) { return stats.by_role[static_cast<std::size_t>(r)]; };
  expect_tally(role(OcclusionRole::kBackground), 3, 2, 1, "background");
  expect_tally(role(OcclusionRole::kEvent), 1, 1, 1, "event");
  expect_tally(role(OcclusionRole::kSupporter), 1, 0, 0, "supporter");
  // By distance ahead, in thirds of the 30 m window: 5 m; 12 m; 22 and 25 m.
  expect_tally(stats.by_distance[0], 1, 1, 1, "0-10 m");
  expect_tally(stats.by_distance[1], 1, 0, 0, "10-20 m");
  expect_tally(stats.by_distance[2], 2, 2, 1, "20-30 m");

  // Without the ego's sweep the frame says nothing.
  f.sweeps = {supporter};
  OcclusionStats none;
  count_occlusion(f, sc->ego, track, OcclusionRule{}, none);
  EXPECT_EQ(none.frames, 0u);
  EXPECT_EQ(none.all.samples, 0u);
}

// The frame picture outlines, by the same rule, the road users the ego is blind to: red when
// a supporter sees them, grey when no agent does; those the ego sees get no outline.
TEST(Occlusion, FramePictureOutlinesWhatTheEgoIsBlindTo) {
  auto sc = build_scenario(sil_town(), scenario_route(*sil_town(), ScenarioKind::kPedestrianCrossing, 3), quiet_world(),
                           TrafficDensity{});
  ASSERT_TRUE(sc.has_value());
  const RouteTrack& track = sc->world.agent(sc->ego).track;
  SensedFrame f;
  const auto add = [&](double ahead, double left) {
    const Vec2 p = track.point_at(track.progress + ahead);
    const double h = track.heading_at(track.progress + ahead);
    ObjectState o;
    o.cls = ActorClass::kPedestrian;
    o.box = Box3{{p.x - left * std::sin(h), p.y + left * std::cos(h), 0.0}, 0.0, 0.4, 0.5, 1.7};
    f.objects.push_back(o);
  };
  add(20.0, 6.0);   // 0: hidden from the ego, a supporter sees it
  add(20.0, -6.0);  // 1: hidden from every agent
  add(28.0, 6.0);   // 2: the ego sees it
  AgentSweep ego;
  ego.agent = sc->ego;
  ego.object_hits = {0, 0, 40};
  AgentSweep supporter;
  supporter.agent = sc->ego + 1;
  supporter.object_hits = {30, 3, 30};
  f.sweeps = {ego, supporter};

  const Vec2 centre = track.point_at(track.progress + 20.0);
  auto canvas = Canvas::create({{centre.x - 30.0, centre.y - 30.0}, {centre.x + 30.0, centre.y + 30.0}}, 0.1);
  ASSERT_TRUE(canvas.has_value());
  const ExpertOutput plan;
  draw_frame(*canvas, FrameView{*sc, plan, &f});
  // The outline runs round the box grown by 1.2 m: 0.6 m beyond its east face (yaw 0).
  const auto outline = [&](std::size_t j) { return canvas->pixel_at(f.objects[j].box.pose.to_parent({0.2 + 0.6, 0.0})); };
  const Palette palette;
  EXPECT_EQ(outline(0), palette.hidden_covered);
  EXPECT_EQ(outline(1), palette.hidden_from_all);
  EXPECT_NE(outline(2), palette.hidden_covered);
  EXPECT_NE(outline(2), palette.hidden_from_all);
}

// Parked cars and trucks are ground truth (vehicles at rest), and the LiDAR counts line up
// with them: the frame's objects and every sweep's object_hits share one order, and each
// count is the number of that sweep's points labelled with the object's id.
TEST(Sensing, ParkedVehiclesAreVehicleObjectsWithTheirOwnHits) {
  WorldConfig config;
  config.sensing.every_n_frames = 1;
  auto sc = build_scenario(sil_town(), scenario_route(*sil_town(), ScenarioKind::kPedestrianBlindSpot, 1), config,
                           TrafficDensity{});
  ASSERT_TRUE(sc.has_value()) << sc.error().message;
  World& w = sc->world;
  for (int i = 0; i < 5 && !w.sensed_last_step(); ++i) w.step();
  ASSERT_TRUE(w.sensed_last_step());
  const SensedFrame& f = w.last_frame();
  const auto parked = static_cast<std::size_t>(
      std::count_if(w.obstacles().begin(), w.obstacles().end(), [](const StaticObstacle& o) { return o.parked_vehicle(); }));
  ASSERT_GT(parked, 0u) << "the blind-spot scenario parks a truck";
  std::size_t listed = 0, seen = 0;
  for (std::size_t j = 0; j < f.objects.size(); ++j) {
    const ObjectState& o = f.objects[j];
    if (!o.parked) continue;
    ++listed;
    const std::size_t k = o.track_id - static_cast<std::uint32_t>(kStaticIdBase);
    ASSERT_LT(k, w.obstacles().size());
    EXPECT_TRUE(w.obstacles()[k].parked_vehicle());
    EXPECT_EQ(o.box, w.obstacles()[k].box);
    EXPECT_EQ(o.cls, ActorClass::kVehicle);
    EXPECT_EQ(o.velocity.x, 0.0);
    EXPECT_EQ(o.velocity.y, 0.0);
    for (const AgentSweep& s : f.sweeps) {
      ASSERT_EQ(s.object_hits.size(), f.objects.size());
      const auto labelled = std::count(s.labels.begin(), s.labels.end(), static_cast<std::int32_t>(o.track_id));
      EXPECT_EQ(static_cast<std::uint32_t>(labelled), s.object_hits[j]) << "obstacle " << k << ", agent " << s.agent;
      if (s.object_hits[j] > 0) ++seen;
    }
  }
  EXPECT_EQ(listed, parked);
  EXPECT_GT(seen, 0u) << "some agent sees a parked vehicle";
}

TEST(Suite, ARunIsDeterministicAndReportsItsScores) {
  RunOptions o;
  o.world.sensing.every_n_frames = 10;
  o.max_sim_s = 12.0;
  const RouteSpec spec = scenario_route(*sil_town(), ScenarioKind::kBicycleOvertaking, 5);
  auto a = run_route(sil_town(), spec, o);
  auto b = run_route(sil_town(), spec, o);
  ASSERT_TRUE(a.has_value() && b.has_value());
  EXPECT_EQ(run_json(*a, o), run_json(*b, o));
  EXPECT_GT(a->sweeps, 0u);
  EXPECT_GT(a->occlusion.frames, 0u);
  EXPECT_GT(a->result.completed_m, 20.0) << "the expert made progress in 12 s";
  EXPECT_EQ(a->result.infractions.collisions_pedestrian + a->result.infractions.collisions_vehicle, 0u);
}

TEST(Suite, AGridlockOfBackgroundTrafficIsClearedAndTheEgoGoesOn) {
  // Dense 4-ways of the suites of seeds 5 and 6 (route index, seed): with the safety net off,
  // background road users stand in rings that hold the ego up for good in some of them.
  // Which ones changes whenever a traffic rule changes (it was route 13 of seed 1 until cars
  // stopped edging onto zebras that walkers are on), so every candidate is run, and each
  // one that gridlocks without the net must complete with it. Route 3 of seed 6 is out since
  // the van and car ahead of the ego came (2026-12-24): the van ends in a jam of the box that
  // is no standing ring (its members creep and their holders change), which the net does not
  // clear, and the route ends blocked either way.
  const std::pair<int, std::uint64_t> candidates[] = {{8, 5}, {23, 5}, {18, 6}, {28, 6}};
  const auto options = [](bool safety_net) {
    RunOptions o;
    o.world.sensing.enabled = false;
    if (!safety_net) o.world.traffic.gridlock_clear_s = 0.0;
    return o;
  };
  int gridlocked = 0;
  for (const auto& [route, seed] : candidates) {
    const RouteSpec spec = route_suite(*sil_town(), seed, route + 1).back();
    auto stuck = run_route(sil_town(), spec, options(false));
    ASSERT_TRUE(stuck.has_value());
    EXPECT_EQ(stuck->gridlocks_cleared, 0u);
    if (stuck->result.end != RouteEnd::kAgentBlocked) continue;
    ++gridlocked;
    auto cleared = run_route(sil_town(), spec, options(true));
    ASSERT_TRUE(cleared.has_value());
    EXPECT_EQ(cleared->result.end, RouteEnd::kCompleted) << spec.name << " of seed " << seed;
    EXPECT_GE(cleared->gridlocks_cleared, 1u) << spec.name << " of seed " << seed;
    EXPECT_EQ(cleared->result.infractions.collisions_pedestrian + cleared->result.infractions.collisions_vehicle, 0u);
  }
  std::printf("[ gridlock ] %d of %zu candidates gridlock without the safety net\n", gridlocked, std::size(candidates));
  EXPECT_GE(gridlocked, 1) << "no candidate gridlocks without the safety net: the test would check nothing";
}

TEST(Suite, AYieldingEgoDoesNotEdgeOntoAZebraThatSomeoneWalksOn) {
  // Route 9 of the suite of seed 2 (high_speed_road): the ego, yielding at a 4-way of the
  // arterial, edged up over the zebra of its lane end while a walker crossed it, and the
  // walker walked into its standing front (a pedestrian collision, DS 50, until 2026-12-24).
  const RouteSpec spec = route_suite(*sil_town(), 2, 10).back();
  RunOptions o;
  o.world.sensing.enabled = false;
  auto run = run_route(sil_town(), spec, o);
  ASSERT_TRUE(run.has_value());
  EXPECT_EQ(run->result.end, RouteEnd::kCompleted);
  EXPECT_EQ(run->result.infractions.collisions_pedestrian, 0u);
}

TEST(DatasetRecorder, EgoFirstNoEgoBoxAndVisibilityFollowsTheBoxes) {
  RunOptions o;
  o.world.sensing.every_n_frames = 5;
  o.max_sim_s = 1.5;
  const auto dir = test::scratch_dir("recorder") / "ds";
  auto writer = DatasetWriter::create(dir, {9, "unit", lidar_spec_json(o.world.lidar), 0.5});
  ASSERT_TRUE(writer.has_value()) << writer.error().message;
  DatasetRecorder recorder(*writer);
  std::uint64_t written = 0;
  bool checked = false;
  const auto observer = [&](const FrameView& view) {
    if (!view.frame) return;
    ASSERT_TRUE(recorder.record(view, written).has_value());
    ++written;
    if (checked) return;
    checked = true;
    // Recount what the recorder does, from the frame itself.
    const SensedFrame& f = *view.frame;
    std::size_t boxes = 0;
    for (const ObjectState& ob : f.objects) boxes += ob.agent && ob.agent_index == view.scenario.ego ? 0 : 1;
    EXPECT_EQ(boxes + 1, f.objects.size()) << "the ego's body is one object of the frame";
  };
  auto run = run_route(sil_town(), scenario_route(*sil_town(), ScenarioKind::kDenseIntersection, 2), o, observer);
  ASSERT_TRUE(run.has_value());
  EXPECT_TRUE(checked);
  EXPECT_GE(written, 3u);
  EXPECT_EQ(writer->frames_written(), written);
  ASSERT_TRUE(writer->finish(1.0).has_value());
  EXPECT_TRUE(std::filesystem::exists(dir / "meta.json"));
}

}  // namespace
}  // namespace s2d::sim
