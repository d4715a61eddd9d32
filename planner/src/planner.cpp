#include "icart/planner/planner.hpp"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <stdexcept>
#include <tuple>

#include "lattice.hpp"
#include "ompl_rrt.hpp"
#include "path.hpp"
#include "world.hpp"

namespace icart::planner {

using namespace detail;
using layout::Box;
using layout::Pose2;

std::size_t dock_start_index(const layout::Trajectory& t, double insertion) {
  if (t.samples.size() < 2) return t.samples.size();
  const auto& end = t.samples.back();
  std::size_t k = t.samples.size() - 1;
  while (k > 0 && std::hypot(t.samples[k - 1].x - end.x, t.samples[k - 1].y - end.y) < insertion - 1e-3) --k;
  return k > 0 ? k - 1 : 0;
}

namespace {
/// The trajectory with the robot standing still at sample k for n more samples (its later
/// samples that much later).
layout::Trajectory standing_at(const layout::Trajectory& t, std::size_t k, std::size_t n) {
  if (n == 0 || k >= t.samples.size()) return t;
  layout::Trajectory out = t;
  layout::TrajectorySample stand = t.samples[k];
  stand.vx = stand.vy = stand.omega = stand.ax = stand.ay = stand.alpha = 0.0;
  out.samples.resize(k + 1);
  out.samples[k] = stand;
  for (std::size_t i = 1; i <= n; ++i) {
    layout::TrajectorySample smp = stand;
    smp.t = stand.t + static_cast<double>(i) * t.dt;
    out.samples.push_back(smp);
  }
  for (std::size_t i = k + 1; i < t.samples.size(); ++i) {
    layout::TrajectorySample smp = t.samples[i];
    smp.t += static_cast<double>(n) * t.dt;
    out.samples.push_back(smp);
  }
  return out;
}
}  // namespace

const char* to_string(Status s) {
  switch (s) {
    case Status::Found: return "found";
    case Status::NoPath: return "no_path";
    case Status::InvalidStart: return "invalid_start";
    case Status::InvalidGoal: return "invalid_goal";
    case Status::Timeout: return "timeout";
  }
  return "?";
}

const char* to_string(Part p) {
  switch (p) {
    case Part::None: return "none";
    case Part::Approach: return "approach";
    case Part::Transport: return "transport";
    case Part::Return: return "return";
  }
  return "?";
}

namespace {

// Lattice expansions per search in plan_job's quick pass.
constexpr std::uint64_t kQuickExpansions = 5000;
// A search not done after this many expansions checks whether it is walled in
// (Lattice::disc_separated), flooding up to kFloodBudget cells from each end.
constexpr std::uint64_t kFloodAfter = 500;
constexpr std::size_t kFloodBudget = 1500;

double ms_since(Clock::time_point t) { return std::chrono::duration<double, std::milli>(Clock::now() - t).count(); }

std::vector<Box> footprint_of(const Shape& s) { return std::vector<Box>(s.parts.begin(), s.parts.begin() + s.n); }

// Geometric result of one segment.
struct Segment {
  enum class Outcome { Ok, StartBlocked, GoalBlocked, NoPath, Timeout } outcome = Outcome::NoPath;
  std::vector<Pose2> path;
  std::string method;
  std::uint64_t checks = 0;
};

}  // namespace

struct Planner::Impl {
  layout::Layout L;
  PlannerOptions opt;
  FastWorld fast;
  FclWorld fcl;
  std::vector<std::optional<layout::CarSpec>> cars;
  Shape robot_shape;
  std::unique_ptr<Lattice> robot_lat, asm_lat;
  std::map<std::tuple<const Lattice*, long, long, long>, std::vector<float>> hmaps;

  Impl(layout::Layout layout, PlannerOptions o)
      : L(std::move(layout)), opt(o), fast(L), fcl(L), cars(L.slots.size()), robot_shape(Shape::robot(L.robot)) {
    if (!(opt.safety_margin >= 0) || !(opt.validation_step > 0) || !(opt.lattice_resolution > 0) ||
        opt.lattice_headings < 4 || !(opt.dt > 0) || !(opt.wait_step > 0) || !(opt.max_wait >= 0) ||
        !(opt.time_clearance >= 0) || !std::isfinite(opt.time_clearance) || !(opt.partner_time_clearance >= 0) ||
        !std::isfinite(opt.partner_time_clearance) || !(opt.lift_s >= 0) ||
        !std::isfinite(opt.lift_s) || !(opt.lower_s >= 0) || !std::isfinite(opt.lower_s))
      throw std::invalid_argument(
          "PlannerOptions: margins >= 0, steps > 0, finite time clearances, lift_s and lower_s >= 0 and at least 4 "
          "headings are required");
    if (opt.method == Method::Lattice || opt.method == Method::Reference) {
      const double res = opt.method == Method::Reference ? 0.25 : opt.lattice_resolution;
      const int K = opt.method == Method::Reference ? 32 : opt.lattice_headings;
      const double w = opt.method == Method::Reference ? 1.0 : 1.5;  // greedy A*: shortcutting straightens it
      robot_lat = std::make_unique<Lattice>(fast, robot_shape, res, K, opt.safety_margin, w);
      asm_lat = std::make_unique<Lattice>(fast, Shape::assembly(L.robot, L.max_car), res, K, opt.safety_margin, w);
    }
  }

  int slot_index(const std::string& id) const {
    for (std::size_t i = 0; i < L.slots.size(); ++i)
      if (L.slots[i].id == id) return static_cast<int>(i);
    return -1;
  }

  // Exact pose -> lattice: slide straight along the pose's own axes (out of a gap or a
  // slot) until a lattice state is reachable by a short straight segment.
  std::vector<Lattice::Seed> connect(Lattice& lat, const Pose2& q, Checker& chk, const Context& ctx,
                                     std::map<int, std::vector<Pose2>>& chains, std::uint64_t& checks) {
    std::vector<Lattice::Seed> seeds;
    const double c = std::cos(q.theta), s = std::sin(q.theta);
    const double dirs[4][2] = {{c, s}, {-c, -s}, {-s, c}, {s, -c}};
    const double step = 0.25, reach = 10.0;
    for (int di = 0; di < 4; ++di) {
      int found = 0;
      bool have_roomy = false;
      Pose2 prev = q;
      for (double d = (di == 0 ? 0.0 : step); d <= reach + 1e-9; d += step) {
        const Pose2 qd{q.x + d * dirs[di][0], q.y + d * dirs[di][1], q.theta};
        if (d > 0 && !chk.segment_free(prev, qd)) break;
        prev = qd;
        if (std::fmod(d + 1e-9, 0.5) > 0.01) continue;
        for (int st : lat.near(qd)) {
          // After the first two, only a state with room to turn (for the descent fast path).
          if (found >= 2 && !lat.roomy(st)) continue;
          if (chains.count(st) || !lat.state_free(st, ctx, checks)) continue;
          const Pose2 p = lat.pose(st);
          if (!chk.segment_free(qd, p)) continue;
          const double cost = d + std::hypot(p.x - qd.x, p.y - qd.y) + 0.5 * std::abs(layout::wrap_angle(p.theta - qd.theta));
          seeds.push_back({st, cost});
          std::vector<Pose2> chain{q};
          if (d > 0) chain.push_back(qd);
          chain.push_back(p);
          chains[st] = chain;
          ++found;
          have_roomy = have_roomy || lat.roomy(st);
          if (have_roomy && found >= 2) break;
        }
        if (found >= 2 && have_roomy) break;
      }
    }
    return seeds;
  }

  const std::vector<float>& heuristic(Lattice& lat, const Pose2& anchor, const std::vector<Lattice::Seed>& seeds,
                                      bool roomy = false) {
    const auto key = std::make_tuple(&lat, std::lround(anchor.x * 100) * (roomy ? -1 : 1), std::lround(anchor.y * 100),
                                     std::lround(layout::wrap_angle(anchor.theta) * 100));
    auto it = hmaps.find(key);
    if (it == hmaps.end()) {
      if (hmaps.size() > 256) hmaps.clear();
      it = hmaps.emplace(key, roomy ? lat.roomy_map(seeds) : lat.distance_map(seeds)).first;
    }
    return it->second;
  }

  // Plans a straight-line-connected SE(2) path a -> b for `shape` (contained in the
  // lattice's shape). `anchor_is_a`: which end is a fixed place (home, bay) whose
  // heuristic map is cached.
  Segment plan_segment(const Pose2& a, const Pose2& b, const Shape& shape, Lattice* lat, bool anchor_is_a,
                       const Context& ctx, Clock::time_point deadline, bool thorough = true) {
    Segment seg;
    Checker chk{&fast, &shape, &ctx, opt.safety_margin, opt.validation_step, 0};
    auto done = [&](Segment::Outcome o) {
      seg.outcome = o;
      seg.checks += chk.checks;
      return seg;
    };
    if (!chk.pose_free(a)) return done(Segment::Outcome::StartBlocked);
    if (!chk.pose_free(b)) return done(Segment::Outcome::GoalBlocked);
    if (Clock::now() >= deadline) return done(Segment::Outcome::Timeout);
    if (opt.method == Method::RrtConnectDefault) {
      seg.method = "rrtconnect-default";
      auto p = rrt_connect(a, b, chk, RrtSettings{true, 0, 0}, deadline);
      if (!p) return done(Clock::now() >= deadline ? Segment::Outcome::Timeout : Segment::Outcome::NoPath);
      seg.path = *p;
      return done(Segment::Outcome::Ok);
    }
    if (opt.method == Method::RrtConnect) {
      seg.method = "rrtconnect";
      auto p = rrt_connect(a, b, chk, RrtSettings{false, 2.0, opt.validation_step}, deadline);
      if (!p) return done(Clock::now() >= deadline ? Segment::Outcome::Timeout : Segment::Outcome::NoPath);
      seg.path = shortcut(*p, chk, deadline);
      return done(Segment::Outcome::Ok);
    }
    seg.method = "lattice";
    if (chk.segment_free(a, b)) {
      seg.path = {a, b};
      return done(Segment::Outcome::Ok);
    }
    std::map<int, std::vector<Pose2>> chains_a, chains_b;
    auto seeds_a = connect(*lat, a, chk, ctx, chains_a, seg.checks);
    auto seeds_b = connect(*lat, b, chk, ctx, chains_b, seg.checks);
    bool exhausted = false;
    if (!seeds_a.empty() && !seeds_b.empty()) {
      const auto& anchor_seeds = anchor_is_a ? seeds_a : seeds_b;
      const auto& h = heuristic(*lat, anchor_is_a ? a : b, anchor_seeds);
      const auto& hr = heuristic(*lat, anchor_is_a ? a : b, anchor_seeds, true);
      // Fast path: follow the distance map downhill (the inscribed disc's 2D shortest path)
      // with the heading turning evenly from one end's to the other's; kept if every
      // segment of it is clear for the real footprint.
      if (opt.method == Method::Lattice) {
        const auto& from_seeds = anchor_is_a ? seeds_b : seeds_a;
        const auto& from_chains = anchor_is_a ? chains_b : chains_a;
        const auto& to_chains = anchor_is_a ? chains_a : chains_b;
        const Lattice::Seed* best = nullptr;
        double best_f = std::numeric_limits<double>::infinity();
        for (const auto& sd : from_seeds) {
          const double f = sd.cost + static_cast<double>(lat->h_at(sd.state, hr));
          if (f < best_f) {
            best_f = f;
            best = &sd;
          }
        }
        if (best) {
          const auto cells = lat->descend(best->state, hr);
          // The anchor seed at the last cell.
          const std::vector<Pose2>* end_chain = nullptr;
          if (!cells.empty())
            for (const auto& [stt, ch] : to_chains) {
              const Pose2 p = lat->pose(stt);
              if (std::abs(p.x - cells.back().x) < 1e-6 && std::abs(p.y - cells.back().y) < 1e-6) {
                end_chain = &ch;
                break;
              }
            }
          if (end_chain) {
            const auto& start_chain = from_chains.at(best->state);
            const double th0 = start_chain.back().theta;
            const double th1 = end_chain->back().theta;
            std::vector<Pose2> raw = start_chain;
            double total = 0;
            for (std::size_t k = 1; k < cells.size(); ++k) total += std::hypot(cells[k].x - cells[k - 1].x, cells[k].y - cells[k - 1].y);
            double run_len = 0;
            for (std::size_t k = 1; k + 1 < cells.size(); ++k) {
              run_len += std::hypot(cells[k].x - cells[k - 1].x, cells[k].y - cells[k - 1].y);
              const double u = total > 0 ? run_len / total : 1.0;
              raw.push_back({cells[k].x, cells[k].y, th0 + u * layout::wrap_angle(th1 - th0)});
            }
            for (auto it = end_chain->rbegin(); it != end_chain->rend(); ++it) raw.push_back(*it);
            bool ok = true;
            for (std::size_t k = 1; k < raw.size() && ok; ++k) ok = chk.segment_free(raw[k - 1], raw[k]);
            if (ok) {
              if (!anchor_is_a) {
              } else {
                std::reverse(raw.begin(), raw.end());
              }
              seg.method = "lattice-descent";
              seg.path = shortcut(raw, chk, deadline);
              return done(Segment::Outcome::Ok);
            }
          }
        }
      }
      // A search still going after a few hundred expansions may be walled in (say by the
      // partner standing at its start, or held at home): then the lattice has no path and
      // the A* would search all of it to find that out. A flood of the inscribed disc over
      // the cells tells at a fraction of the cost; otherwise the search starts again in full.
      SearchStats st;
      auto search = [&](std::uint64_t max_expansions) {
        st = SearchStats{};
        st.max_expansions = max_expansions;
        return anchor_is_a ? lat->search(seeds_b, seeds_a, h, ctx, deadline, st)
                           : lat->search(seeds_a, seeds_b, h, ctx, deadline, st);
      };
      // The quick pass of plan_job gives up early (another order or side assignment of the
      // robots is tried next; the thorough pass comes back here without a limit).
      const std::uint64_t cap = thorough ? ~std::uint64_t{0} : kQuickExpansions;
      auto states = search(std::min<std::uint64_t>(cap, kFloodAfter));
      bool separated = false;
      if (!states && !st.exhausted && !st.timed_out && cap > kFloodAfter) {
        const std::uint64_t first_checks = st.checks;
        separated = opt.method == Method::Lattice && lat->disc_separated(seeds_a, seeds_b, ctx, kFloodBudget);
        if (separated) {
          st.exhausted = true;
          if (std::getenv("ICART_PLANNER_DEBUG"))
            std::fprintf(stderr, "segment: shape n=%d seeds %zu/%zu walled in (disc flood after %llu expansions)\n", shape.n,
                         seeds_a.size(), seeds_b.size(), static_cast<unsigned long long>(kFloodAfter));
        } else {
          states = search(cap);
          st.checks += first_checks;
        }
      }
      seg.checks += st.checks;
      if (!separated && std::getenv("ICART_PLANNER_DEBUG"))
        std::fprintf(stderr, "segment: shape n=%d seeds %zu/%zu expansions %llu checks %llu %s\n", shape.n, seeds_a.size(),
                     seeds_b.size(), static_cast<unsigned long long>(st.expansions), static_cast<unsigned long long>(st.checks),
                     states ? "found" : "none");
      if (st.timed_out) return done(Segment::Outcome::Timeout);
      exhausted = st.exhausted;
      if (states) {
        // Order a -> b.
        if (anchor_is_a) std::reverse(states->begin(), states->end());
        std::vector<Pose2> raw = chains_a[states->front()];
        for (std::size_t i = 1; i + 1 < states->size(); ++i) raw.push_back(lat->pose((*states)[i]));
        const auto& cb = chains_b[states->back()];
        for (auto it = cb.rbegin(); it != cb.rend(); ++it) raw.push_back(*it);
        if (opt.method == Method::Reference) {
          // The reference keeps its fine lattice path and straightens it as far as it goes.
          seg.path = shortcut(raw, chk, Clock::time_point::max());
        } else {
          seg.path = shortcut(raw, chk, deadline);
        }
        return done(Segment::Outcome::Ok);
      }
    } else {
      exhausted = true;
    }
    (void)exhausted;
    if (!thorough) return done(Segment::Outcome::NoPath);
    // Fallback: OMPL RRTConnect with a garage-sized range and checking resolution.
    seg.method = "rrtconnect";
    const auto budget = std::min(deadline, Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                              std::chrono::duration<double>(opt.fallback_budget)));
    auto p = rrt_connect(a, b, chk, RrtSettings{false, 2.0, opt.validation_step}, budget);
    if (!p) return done(Clock::now() >= deadline ? Segment::Outcome::Timeout : Segment::Outcome::NoPath);
    seg.path = shortcut(*p, chk, deadline);
    return done(Segment::Outcome::Ok);
  }

  // Smallest wait (multiple of wait_step) before `traj` such that it, and standing at its
  // start from `hold_from`, conflict with nothing reserved: other jobs' reservations with
  // the time clearance, this job's own (`own`) without. `tails` follow the segment and are
  // delayed with it (hold_from and a finite hold_until too): what the segment leaves behind,
  // such as the car set down at the transport's drop-off; they are checked against the
  // other jobs only. w.tail names the tail that conflicted last, if one did.
  struct Wait {
    std::optional<double> delay;
    std::optional<Conflict> conflict;
    std::string tail;
    bool at_start = false;  ///< the last conflict was met while waiting at its first pose
    bool timed_out = false;
  };
  Wait find_wait(const layout::Trajectory& traj, const std::vector<Box>& fp, double hold_from, double hold_after,
                 const ReservationTable& others, const ReservationTable& own, const std::string& job,
                 Clock::time_point deadline, const std::vector<Reservation>& tails = {}) {
    Wait w;
    for (double d = 0; d <= opt.max_wait + 1e-9; d += opt.wait_step) {
      if (Clock::now() >= deadline) {
        w.timed_out = true;
        return w;
      }
      Reservation cand{job, "candidate", layout::shifted(traj, d), fp, hold_from, 0};
      cand.hold_until = std::isfinite(hold_after) ? cand.trajectory.end_time() + hold_after : hold_after;
      auto c = others.first_conflict(cand, job, opt.time_clearance);
      if (!c) c = own.first_conflict(cand, {}, opt.partner_time_clearance);
      w.tail.clear();
      // When and until when the reservation that conflicted holds its last pose.
      double arrives = cand.trajectory.end_time(), leaves = cand.end();
      for (std::size_t i = 0; i < tails.size() && !c; ++i) {
        Reservation t = tails[i];
        t.trajectory = layout::shifted(t.trajectory, d);
        t.hold_from += d;
        if (std::isfinite(t.hold_until)) t.hold_until += d;
        c = others.first_conflict(t, job, opt.time_clearance);
        if (c) {
          w.tail = t.label;
          arrives = t.trajectory.end_time();
          leaves = t.end();
        }
      }
      if (!c) {
        w.delay = d;
        return w;
      }
      // Met while holding its last pose: every delay that still has it arrive there before
      // then meets the same (what is checked at that instant does not depend on the delay),
      // so those are skipped; the delay found is the one the plain search would find.
      if (c->time >= arrives && c->time <= leaves) {
        const double skip = std::ceil((c->time - arrives) / opt.wait_step - 1e-9) - 1;
        if (skip > 0) d += skip * opt.wait_step;
      }
      if (std::getenv("ICART_PLANNER_DEBUG") && (d == 0 || c->permanent || d + opt.wait_step > opt.max_wait))
        std::fprintf(stderr, "wait %.1f: conflict with %s at t=%.2f%s (candidate %.2f..%.2f)\n", d, c->label.c_str(), c->time, c->permanent ? " permanent" : "",
                     cand.trajectory.start_time(), cand.trajectory.end_time());
      w.conflict = c;
      w.at_start = w.tail.empty() && c->time <= cand.trajectory.start_time() + 1e-9;
      if (c->permanent) break;  // standing still for good against standing still for good
    }
    return w;
  }
};

Planner::Planner(layout::Layout layout, PlannerOptions options)
    : impl_(std::make_unique<Impl>(std::move(layout), options)) {}
Planner::~Planner() = default;

const layout::Layout& Planner::layout() const { return impl_->L; }
const PlannerOptions& Planner::options() const { return impl_->opt; }

void Planner::park_car(const std::string& slot_id, const layout::CarSpec& car) {
  const int i = impl_->slot_index(slot_id);
  if (i < 0) throw std::invalid_argument("park_car: unknown slot '" + slot_id + "'");
  if (!(car.length > 0 && car.width > 0) || car.length > impl_->L.max_car.length || car.width > impl_->L.max_car.width)
    throw std::invalid_argument("park_car: car size outside (0, max_car] for slot '" + slot_id + "'");
  const Box b = layout::car_box(car, impl_->L.slots[static_cast<std::size_t>(i)].pose);
  impl_->cars[static_cast<std::size_t>(i)] = car;
  impl_->fast.set_car(i, b);
  impl_->fcl.set_car(i, b);
}

void Planner::remove_car(const std::string& slot_id) {
  const int i = impl_->slot_index(slot_id);
  if (i < 0) throw std::invalid_argument("remove_car: unknown slot '" + slot_id + "'");
  impl_->cars[static_cast<std::size_t>(i)].reset();
  impl_->fast.set_car(i, std::nullopt);
  impl_->fcl.set_car(i, std::nullopt);
}

std::optional<layout::CarSpec> Planner::car_in(const std::string& slot_id) const {
  const int i = impl_->slot_index(slot_id);
  if (i < 0) return std::nullopt;
  return impl_->cars[static_cast<std::size_t>(i)];
}

bool Planner::footprint_free(const std::vector<Box>& boxes) const {
  const Context ctx;
  for (const auto& b : boxes)
    if (impl_->fcl.collides(b, ctx)) return false;
  return true;
}

JobPlan Planner::plan_job(const JobRequest& req, const ReservationTable& table) {
  Impl& I = *impl_;
  const auto t_begin = Clock::now();
  JobPlan out;
  out.job_id = req.job_id;
  auto finish = [&](Status s, Part part, const std::string& robot, const std::string& msg) {
    out.status = s;
    out.failed_part = s == Status::Found ? Part::None : part;
    out.failed_robot = robot;
    out.message = msg;
    out.planning_ms = ms_since(t_begin);
    for (const auto& sg : out.segments) out.collision_checks += sg.collision_checks;
    if (s != Status::Found) {
      out.robots = {};
      out.transport = {};
      out.transport_path.clear();
      out.reservations.clear();
    }
    return out;
  };
  const bool park = req.kind == JobKind::Park;
  const auto* slot = I.L.find_slot(req.slot_id);
  const auto* bay = I.L.find_bay(req.bay_id);
  const Status slot_bad = park ? Status::InvalidGoal : Status::InvalidStart;
  const Status bay_bad = park ? Status::InvalidStart : Status::InvalidGoal;
  if (!slot) return finish(slot_bad, Part::Transport, "", "unknown slot '" + req.slot_id + "'");
  if (!bay) return finish(bay_bad, Part::Transport, "", "unknown bay '" + req.bay_id + "'");
  if (park && bay->kind == layout::Bay::Kind::Exit)
    return finish(Status::InvalidStart, Part::Transport, "", "bay '" + bay->id + "' is an exit bay");
  if (!park && bay->kind == layout::Bay::Kind::Entry)
    return finish(Status::InvalidGoal, Part::Transport, "", "bay '" + bay->id + "' is an entry bay");
  if (!(req.car.length > 0 && req.car.width > 0) || req.car.length > I.L.max_car.length || req.car.width > I.L.max_car.width)
    return finish(park ? Status::InvalidStart : Status::InvalidGoal, Part::Transport, "",
                  "car size outside what the garage takes (max " + std::to_string(I.L.max_car.length) + " x " +
                      std::to_string(I.L.max_car.width) + " m)");
  const int si = I.slot_index(req.slot_id);
  if (park && I.cars[static_cast<std::size_t>(si)])
    return finish(Status::InvalidGoal, Part::Transport, "", "slot '" + req.slot_id + "' is occupied");
  if (!park && !I.cars[static_cast<std::size_t>(si)])
    return finish(Status::InvalidStart, Part::Transport, "", "no car in slot '" + req.slot_id + "'");
  auto finite = [](const Pose2& p) { return std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.theta); };
  for (const auto& r : req.robots) {
    if (!finite(r.pose)) return finish(Status::InvalidStart, Part::Approach, r.id, "robot " + r.id + "'s pose is not finite");
    if (!finite(r.home)) return finish(Status::InvalidGoal, Part::Return, r.id, "robot " + r.id + "'s home is not finite");
  }
  for (const auto& p : req.standing_robots)
    if (!finite(p)) return finish(Status::InvalidStart, Part::Approach, "", "a standing robot's pose is not finite");
  for (std::size_t k = 0; k < req.extra_cars.size(); ++k) {
    const auto& c = req.extra_cars[k];
    if (!finite(c.pose) || !std::isfinite(c.car.length) || !std::isfinite(c.car.width) || !(c.car.length > 0) ||
        !(c.car.width > 0))
      return finish(Status::InvalidStart, Part::Approach, "",
                    "extra car " + std::to_string(k) + ": its pose must be finite and its length and width > 0");
  }
  if (req.car_pose && !finite(*req.car_pose))
    return finish(Status::InvalidStart, Part::Transport, "", "the car's pose is not finite");
  if (!std::isfinite(req.start_time))
    return finish(Status::InvalidStart, Part::Approach, "", "start_time is not finite");
  if (req.robots[0].id.empty() || req.robots[0].id == req.robots[1].id)
    return finish(Status::InvalidStart, Part::Approach, "", "the job needs two distinct robot ids");
  const layout::CarSpec car = park ? req.car : *I.cars[static_cast<std::size_t>(si)];
  const Pose2 car_from = req.car_pose.value_or(park ? bay->pose : slot->pose);
  const Pose2 car_to = park ? slot->pose : bay->pose;
  if (Clock::now() >= req.deadline) return finish(Status::Timeout, Part::Approach, req.robots[0].id, "deadline already passed");

  const Shape asm_shape = Shape::assembly(I.L.robot, car);
  const Shape& rshape = I.robot_shape;
  // Docking geometry on both sides of the car, at pick-up and drop-off.
  const double off = layout::dock_offset(I.L.robot, car);
  auto dock = [&](const Pose2& car_pose, int side) { return layout::compose(car_pose, {0, side * off, 0}); };
  auto predock = [&](const Pose2& car_pose, int side) {
    return layout::compose(car_pose, {0, side * (off + I.L.robot.insertion), 0});
  };
  // A box standing for a reservation (an idle robot, the partner at its start, a place
  // held for good) is grown so that the checks, which add the safety margin, keep the
  // reservation table's margin from it: what a reservation check would refuse later.
  const double held_extra = std::max(0.0, table.margin() - I.opt.safety_margin);
  Context base;
  // Idle robots are future starts: their next job's first motion is checked against every
  // reservation with the table's margin, so a plan passing one closer than that would block
  // its next job (or pass it that close as it leaves). One standing closer than that to a
  // place this job must reach (its robots' starts and homes, the docking places, the
  // assembly at the pick-up and the drop-off) keeps its plain footprint: the job is still
  // possible, as before.
  std::vector<Box> ends;
  for (const auto& r : req.robots)
    for (const Pose2& q : {r.pose, r.home}) ends.push_back(rshape.at(q, I.opt.safety_margin)[0]);
  for (const Pose2& c : {car_from, car_to}) {
    for (int side : {+1, -1}) ends.push_back(rshape.at(predock(c, side), I.opt.safety_margin)[0]);
    const auto parts = asm_shape.at(c, I.opt.safety_margin);
    ends.insert(ends.end(), parts.begin(), parts.begin() + asm_shape.n);
  }
  for (const auto& p : req.standing_robots) {
    const Box plain = layout::robot_box(I.L.robot, p), grown = layout::inflated(plain, held_extra);
    const bool near_end = std::any_of(ends.begin(), ends.end(), [&](const Box& e) { return layout::overlaps(e, grown); });
    base.add(near_end ? plain : grown);
  }
  for (const auto& c : req.extra_cars) base.add(layout::car_box(c.car, c.pose));
  Context ctx_app = base, ctx_tr = base, ctx_ret = base;
  if (park) {
    ctx_app.add(layout::car_box(car, car_from));
  }
  if (!park) {
    ctx_tr.exclude_slot = si;
    ctx_ret.exclude_slot = si;
  }
  ctx_ret.add(layout::car_box(car, car_to));
  Context ins_app = ctx_app, ins_ret = ctx_ret;  // docking/undocking: the car being docked to is not an obstacle
  if (park) ins_app.exclude_extra = static_cast<int>(ctx_app.extra.size()) - 1;
  else ins_app.exclude_slot = si;
  ins_ret.exclude_extra = static_cast<int>(ctx_ret.extra.size()) - 1;

  // Entry and exit bays are for cars: a car may be set down in one at any time after this
  // plan is made, so a segment keeps out of every bay's footprint except the job's own bay
  // where it works there (park: the approaches and the transport out of it; retrieve: the
  // transport into it and the returns out of it) and a bay its start already lies in (it
  // leaves it). The bays are extras of the segment's context: the lattice search, the fast
  // checks and the dense FCL validation all see them.
  auto keep_out = [&](Context c, const Shape& s, const std::vector<Pose2>& starts, bool own_bay) {
    if (!I.opt.bays_for_cars) return c;
    for (const auto& b : I.L.bays) {
      if (own_bay && &b == bay) continue;
      const Box box{b.pose, b.length, b.width};
      bool inside = false;
      for (const auto& q : starts) {
        const auto parts = s.at(q, 0);
        for (int pi = 0; pi < s.n && !inside; ++pi) inside = layout::overlaps(parts[static_cast<std::size_t>(pi)], box);
      }
      if (inside) continue;
      c.add(box);
      c.kept_out += (c.kept_out.empty() ? "" : ", ") + b.id;
    }
    return c;
  };

  const double m = I.opt.safety_margin;
  auto pose_ok = [&](const Shape& s, const Context& c, const Pose2& q) {
    Checker chk{&I.fast, &s, &c, m, I.opt.validation_step, 0};
    return chk.pose_free(q);
  };
  auto seg_ok = [&](const Shape& s, const Context& c, const Pose2& a, const Pose2& b) {
    Checker chk{&I.fast, &s, &c, m, I.opt.validation_step, 0};
    return chk.segment_free(a, b);
  };
  // Starts.
  for (const auto& r : req.robots)
    if (!pose_ok(rshape, ctx_app, r.pose))
      return finish(Status::InvalidStart, Part::Approach, r.id, "robot " + r.id + " starts in collision or outside the garage");
  if (!pose_ok(asm_shape, ctx_tr, car_from))
    return finish(Status::InvalidStart, Part::Transport, "", "the carried assembly does not fit at the pick-up pose");
  if (!pose_ok(asm_shape, ctx_tr, car_to))
    return finish(Status::InvalidGoal, Part::Transport, "", "the carried assembly does not fit at the drop-off pose");
  for (const auto& r : req.robots)
    if (!pose_ok(rshape, ctx_ret, r.home))
      return finish(Status::InvalidGoal, Part::Return, r.id, "robot " + r.id + "'s home is blocked or outside the garage");
  for (int side : {+1, -1}) {
    const char* sn = side > 0 ? "left" : "right";
    if (!pose_ok(rshape, ctx_app, predock(car_from, side)) || !seg_ok(rshape, ins_app, predock(car_from, side), dock(car_from, side)))
      return finish(Status::InvalidGoal, Part::Approach, "", std::string("the docking place on the car's ") + sn + " side is blocked");
    if (!pose_ok(rshape, ctx_ret, predock(car_to, side)) || !seg_ok(rshape, ins_ret, dock(car_to, side), predock(car_to, side)))
      return finish(Status::InvalidGoal, Part::Return, "", std::string("undocking on the car's ") + sn + " side at the drop-off is blocked");
  }
  // The pair in a canonical order (by robot id), so that nothing below depends on the order
  // the caller lists the two robots in; the plan is written back in the request's order.
  const std::array<std::size_t, 2> rix = req.robots[0].id < req.robots[1].id ? std::array<std::size_t, 2>{0, 1}
                                                                             : std::array<std::size_t, 2>{1, 0};
  const RobotStart* R[2] = {&req.robots[rix[0]], &req.robots[rix[1]]};
  // Side assignment (which robot docks on which side of the car): both are tried, the
  // cheaper first by straight-line distance (starts to pre-dock poses at the pick-up, and
  // pre-dock poses at the drop-off to homes); ties go to the first robot by id on the left.
  auto dist = [](const Pose2& a, const Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); };
  auto assignment_cost = [&](int s0) {
    return dist(R[0]->pose, predock(car_from, s0)) + dist(R[1]->pose, predock(car_from, -s0)) +
           dist(predock(car_to, s0), R[0]->home) + dist(predock(car_to, -s0), R[1]->home);
  };
  const int best_side0 = assignment_cost(+1) <= assignment_cost(-1) ? +1 : -1;
  int sides[2] = {best_side0, -best_side0};  // per canonical robot

  ReservationTable own(table.check_dt(), table.margin());
  const Limits rlim{I.L.robot.max_speed, I.L.robot.max_accel, I.L.robot.max_yaw_rate, I.L.robot.max_yaw_accel};
  const Limits tlim{I.L.transport.max_speed, I.L.transport.max_accel, I.L.transport.max_yaw_rate, I.L.transport.max_yaw_accel};
  const double dt = I.opt.dt;
  const auto rfp = footprint_of(rshape);

  // One segment: geometry, FCL sweep, timing, wait for reservations (detour around
  // reservations that never end if waiting cannot help).
  struct Timed {
    layout::Trajectory traj;
    std::vector<Pose2> path;
    double wait = 0;
  };
  auto run = [&](Part part, const std::string& robot, const Pose2& a, const Pose2& b, const Shape& shape, Lattice* lat,
                 bool anchor_a, Context ctx, const std::vector<Pose2>& prefix, const std::vector<Pose2>& suffix,
                 const Context& ins_ctx, const Limits& lim, double t_ready, double hold_after,
                 const ReservationTable& own_tbl, std::optional<Timed>& res, Status& st, std::string& why,
                 bool thorough, const std::vector<Reservation>& tails_at_ready = {}) {
    const auto t0 = Clock::now();
    SegmentReport rep;
    rep.part = part;
    rep.robot_id = robot;
    const std::string what = part == Part::Transport ? std::string("the transport")
                                                     : "robot " + robot + "'s " + to_string(part);
    for (int attempt = 0; attempt < 2; ++attempt) {
      Segment seg = I.plan_segment(a, b, shape, lat, anchor_a, ctx, req.deadline, thorough);
      rep.collision_checks += seg.checks;
      rep.method = seg.method;
      if (seg.outcome != Segment::Outcome::Ok) {
        // The job's starts and goals were checked up front; a segment's end that is blocked
        // here is blocked by the partner (standing at its start) or by a place reserved for
        // good, which another order of the robots may avoid: NoPath, not an invalid job.
        st = seg.outcome == Segment::Outcome::Timeout ? Status::Timeout : Status::NoPath;
        why = what + (st == Status::Timeout                             ? ": deadline reached while planning"
                      : seg.outcome == Segment::Outcome::StartBlocked ? ": its start is blocked by its partner or a place reserved for good"
                      : seg.outcome == Segment::Outcome::GoalBlocked  ? ": its goal is blocked by its partner or a place reserved for good"
                                                                      : ": no collision-free path") +
              (seg.outcome == Segment::Outcome::NoPath && !ctx.kept_out.empty() ? " keeping out of bay(s) " + ctx.kept_out
                                                                                  : std::string());
        break;
      }
      std::vector<Pose2> path = prefix;
      path.insert(path.end(), seg.path.begin(), seg.path.end());
      path.insert(path.end(), suffix.begin(), suffix.end());
      // Independent dense FCL sweep at validation_step with the safety margin. FCL reports
      // boxes that merely touch as in contact, the fast check does not: sweep with the margin
      // less 1 um so that a pose exactly at the margin is not refused.
      std::uint64_t fc = 0;
      const double fm = std::max(0.0, m - 1e-6);
      bool valid = fcl_valid(I.fcl, shape, ctx, seg.path, fm, I.opt.validation_step, fc);
      if (valid && !prefix.empty())
        valid = fcl_valid(I.fcl, shape, ins_ctx, {prefix.front(), seg.path.front()}, fm, I.opt.validation_step, fc);
      if (valid && !suffix.empty())
        valid = fcl_valid(I.fcl, shape, ins_ctx, {seg.path.back(), suffix.back()}, fm, I.opt.validation_step, fc);
      if (!valid) {
        rep.collision_checks += fc;
        st = Status::NoPath;
        why = what + ": path rejected by the dense FCL validation (method " + seg.method + ")";
        break;
      }
      // Smooth in time: blend through the corners where the blended motion (which cuts
      // each corner) checks clear, fast and FCL; stop at the others, at the pre-dock pose
      // and at both ends.
      std::vector<bool> stops(path.size(), false);
      if (!prefix.empty()) stops[prefix.size()] = true;
      if (!suffix.empty()) stops[path.size() - 1 - suffix.size()] = true;
      Checker bchk{&I.fast, &shape, &ctx, m, I.opt.validation_step, 0};
      const double dtv = I.opt.validation_step / (lim.v + shape.radius * lim.w);
      std::optional<TimedPath> tp;
      for (std::size_t iter = 0; iter <= path.size(); ++iter) {
        tp.emplace(path, stops, lim);
        bool bad = false;
        for (const auto& bl : tp->corner_blends()) {
          for (double tt = bl.t0; tt <= bl.t1 + 1e-12 && !bad; tt += dtv) {
            layout::TrajectorySample smp;
            tp->eval(tt, smp);
            const Pose2 q{smp.x, smp.y, smp.theta};
            bool ok = bchk.pose_free(q);
            if (ok) {
              const auto boxes = shape.at(q, fm);
              for (int pi = 0; pi < shape.n && ok; ++pi) {
                ++fc;
                ok = !I.fcl.collides(boxes[static_cast<std::size_t>(pi)], ctx);
              }
            }
            if (!ok) {
              stops[bl.vertex] = true;
              bad = true;
            }
          }
          if (bad) break;
        }
        if (!bad) break;
      }
      rep.collision_checks += bchk.checks + fc;
      layout::Trajectory traj = tp->sampled(t_ready, dt);
      const auto fp = footprint_of(shape);
      // Tails are given as if the segment ended at t_ready: they start where it ends.
      std::vector<Reservation> tails = tails_at_ready;
      for (auto& tl : tails) {
        const double end = traj.end_time() - t_ready;
        tl.trajectory = layout::shifted(tl.trajectory, end);
        tl.hold_from += end;
        if (std::isfinite(tl.hold_until)) tl.hold_until += end;
      }
      Impl::Wait w = I.find_wait(traj, fp, t_ready, hold_after, table, own_tbl, req.job_id, req.deadline, tails);
      if (w.timed_out) {
        st = Status::Timeout;
        why = what + ": deadline reached while waiting for reserved motions";
        break;
      }
      if (w.delay) {
        res = Timed{layout::shifted(traj, *w.delay), path, *w.delay};
        rep.length_m = path_length(path);
        rep.duration_s = res->traj.duration();
        rep.wait_s = *w.delay;
        rep.planning_ms = ms_since(t0);
        out.segments.push_back(rep);
        return;
      }
      // Waiting does not help: detour around reservations that hold a place for good.
      bool added = false;
      const ReservationTable* tbls[2] = {&table, &own_tbl};
      for (const ReservationTable* tb : tbls)
        for (const auto& e : tb->entries())
          if (e.job_id != req.job_id || tb == &own_tbl)
            if (!std::isfinite(e.end())) {
              for (const auto& bx : e.at(e.trajectory.end_time())) {
                ctx.add(layout::inflated(bx, held_extra));
                added = true;
              }
            }
      st = Status::NoPath;
      why = what + (w.tail.empty() ? std::string() : " (" + w.tail + ")") + ": blocked by reserved motion '" +
            (w.conflict ? w.conflict->label : std::string("?")) + "' of job " +
            (w.conflict ? w.conflict->job_id : std::string("?")) + (w.at_start ? " where it stands before it moves" : "");
      if (!added || attempt == 1) break;
    }
    rep.planning_ms = ms_since(t0);
    out.segments.push_back(rep);
  };

  // One attempt at the job with the current `sides`: approaches, transport, returns.
  // `quick`: lattice searches give up after a bounded number of expansions and the OMPL
  // fallback is not run (another order or assignment usually works at once); the thorough
  // pass searches each lattice completely and then runs the fallback.
  struct Failure {
    Status status = Status::NoPath;
    Part part = Part::None;
    std::string robot, why;
    std::vector<SegmentReport> segments;
  };
  const double inf = std::numeric_limits<double>::infinity();
  const std::string car_label = "car at " + (park ? "slot " + slot->id : "bay " + bay->id);
  std::optional<Timed> app[2], tr, ret[2];  // per canonical robot
  double T2 = 0;
  auto attempt = [&](bool quick) -> std::optional<Failure> {
    out.segments.clear();
    Status st = Status::Found;
    std::string why;
    auto fail = [&](Part part, const std::string& robot) {
      return Failure{st == Status::Found ? Status::NoPath : st, part, robot, why, out.segments};
    };
    // The dock is one step for both robots: the server sends it once both stand at their
    // pre-dock poses, so the robot that gets there first stands there until its partner's
    // dock starts, then docks with it (or, if standing there is in the way, sets off that
    // much later). Its reservation says so, and must be clear; else the other order is
    // tried. Planned docking at once, a robot that stood at its pre-dock pose 5 s longer
    // than its plan was in the way of another pair's approach (2-pair benchmark, R1 / R3).
    std::string failed_e;
    // Robot n's approach as a reservation: held at its start from the job's start, and
    // docked until the transport.
    auto approach_reservation = [&](int n, const layout::Trajectory& t) {
      return Reservation{req.job_id, R[n]->id + " approach", t, rfp, req.start_time, inf};
    };
    // `second`: the robot planned last (its approach keeps clear of its partner's through
    // the reservation check, made with it as the candidate; the same check is made here).
    auto wait_for_partner = [&](int second) -> bool {
      std::optional<Conflict> c;
      int e = 0;
      double wait = 0;
      for (int round = 0; round < 3; ++round) {
        std::size_t k[2];
        for (int n = 0; n < 2; ++n) k[n] = dock_start_index(app[n]->traj, I.L.robot.insertion);
        const double d0 = app[0]->traj.samples[k[0]].t, d1 = app[1]->traj.samples[k[1]].t;
        e = d0 <= d1 ? 0 : 1;  // the one that gets there first
        const layout::Trajectory& te = app[e]->traj;
        const auto wait_n = static_cast<std::size_t>(std::ceil(std::abs(d1 - d0) / te.dt - 1e-6));
        wait = static_cast<double>(wait_n) * te.dt;
        // Standing at its pre-dock pose until then.
        layout::Trajectory held = standing_at(te, k[e], wait_n);
        ReservationTable own2(table.check_dt(), table.margin());
        (void)own2.commit({approach_reservation(1 - e, app[1 - e]->traj)});
        auto conflict = [&](const layout::Trajectory& t) {
          const Reservation cand = approach_reservation(e, t);
          auto cc = table.first_conflict(cand, req.job_id, I.opt.time_clearance);
          if (cc) return cc;
          if (second == e) return own2.first_conflict(cand, {}, I.opt.partner_time_clearance);
          ReservationTable mine(table.check_dt(), table.margin());
          (void)mine.commit({cand});
          return mine.first_conflict(approach_reservation(1 - e, app[1 - e]->traj), {}, I.opt.partner_time_clearance);
        };
        c = conflict(held);
        // Or it waits where it starts and sets off that much later (its partner may pass
        // its pre-dock pose on the way to its own).
        if (c && wait_n > 0) {
          layout::Trajectory later = layout::shifted(te, wait);
          if (!conflict(later)) {
            held = std::move(later);
            c.reset();
          }
        }
        if (!c) {
          app[e]->traj = std::move(held);
          own = std::move(own2);
          (void)own.commit({approach_reservation(e, app[e]->traj)});
          return true;
        }
        if (round == 2) break;
        // Or it is planned again from its start, leaving no earlier than that, round its
        // partner's approach; then whichever gets there first waits as above.
        std::optional<Timed> re;
        Status st2 = Status::Found;
        std::string why2;
        const std::size_t mark = out.segments.size();
        run(Part::Approach, R[e]->id, R[e]->pose, predock(car_from, sides[e]), rshape, I.robot_lat.get(), true,
            keep_out(ctx_app, rshape, {R[e]->pose}, park), {}, {dock(car_from, sides[e])},
            keep_out(ins_app, rshape, {R[e]->pose}, park), rlim, req.start_time + wait, inf, own2, re, st2, why2, !quick);
        if (!re) {
          out.segments.resize(mark);
          break;
        }
        // Its new segment report replaces the old one.
        for (std::size_t i = 0; i < mark; ++i)
          if (out.segments[i].part == Part::Approach && out.segments[i].robot_id == R[e]->id) {
            out.segments[i] = out.segments.back();
            break;
          }
        out.segments.resize(mark);
        app[e] = std::move(re);
        second = e;
      }
      st = Status::NoPath;
      why = R[e]->id + " approach: waiting " + std::to_string(wait).substr(0, 4) +
            " s for its partner, at its pre-dock pose or where it starts, it meets reserved motion '" +
            (c ? c->label : std::string("?")) + "' of job " + (c ? c->job_id : std::string("?"));
      failed_e = R[e]->id;
      return false;
    };
    // 1. Approaches, one after the other: the first keeps clear of its partner standing at
    // its start (grown by the reservation margin), the second keeps clear of the first
    // through its reservation. Both orders are tried.
    bool ok = false;
    std::string failed;
    for (int order = 0; order < 2 && !ok; ++order) {
      const std::size_t seg_mark = out.segments.size();
      own = ReservationTable(table.check_dt(), table.margin());
      app[0].reset();
      app[1].reset();
      ok = true;
      for (int k = 0; k < 2 && ok; ++k) {
        const int n = order == 0 ? k : 1 - k;
        const RobotStart& r = *R[n];
        Context cx = ctx_app;
        if (k == 0) cx.add(layout::inflated(layout::robot_box(I.L.robot, R[1 - n]->pose), held_extra));
        run(Part::Approach, r.id, r.pose, predock(car_from, sides[n]), rshape, I.robot_lat.get(), true,
            keep_out(cx, rshape, {r.pose}, park), {}, {dock(car_from, sides[n])},
            keep_out(ins_app, rshape, {r.pose}, park), rlim, req.start_time, inf, own, app[n], st, why, !quick);
        if (!app[n] || own.commit({approach_reservation(n, app[n]->traj)})) {
          ok = false;
          if (order == 0 || failed.empty()) failed = r.id;
        }
      }
      if (st == Status::Timeout) return fail(Part::Approach, failed);
      if (ok && !wait_for_partner(order == 0 ? 1 : 0)) {  // then the other order
        ok = false;
        if (order == 0 || failed.empty()) failed = failed_e;
      }
      if (!ok && order == 0) out.segments.resize(seg_mark);
    }
    if (!ok) return fail(Part::Approach, failed);
    // 2. Transport, once both robots are docked.
    const double T1 = std::max(app[0]->traj.end_time(), app[1]->traj.end_time());
    tr.reset();
    ReservationTable none(table.check_dt(), table.margin());
    // What the transport leaves at its drop-off is checked with it, so that it waits (or
    // fails naming it) rather than commit refusing the plan: the car, set down there for
    // good, and the assembly held there a little longer while the robots lower and undock
    // (their returns, planned next, check the rest).
    // The transport starts lift_s after both are docked (the assembly stands at the pick-up
    // meanwhile: the approaches hold the robots there until it starts), and the returns
    // lower_s after it ends (the transport's hold at the drop-off).
    const double T_lifted = T1 + I.opt.lift_s;
    const std::vector<Reservation> drop_off{
        {req.job_id, car_label, standing(car_to, T_lifted, dt), footprint_of(Shape::car(car)), T_lifted, inf}};
    const Context tr_ctx = keep_out(ctx_tr, asm_shape, {car_from}, true);
    run(Part::Transport, "", car_from, car_to, asm_shape, I.asm_lat.get(), park, tr_ctx, {}, {}, tr_ctx, tlim, T_lifted,
        std::max(I.opt.lower_s, I.opt.time_clearance), none, tr, st, why, true, drop_off);
    if (!tr) return fail(Part::Transport, "");
    T2 = tr->traj.end_time() + I.opt.lower_s;
    // 3. Returns: straight out sideways, then home; the second keeps clear of the first
    // (and of its home once it is there: one home may lie behind the other). Both orders.
    ok = false;
    failed.clear();
    for (int order = 0; order < 2 && !ok; ++order) {
      const std::size_t seg_mark = out.segments.size();
      ReservationTable own_ret(table.check_dt(), table.margin());
      ret[0].reset();
      ret[1].reset();
      ok = true;
      for (int k = 0; k < 2 && ok; ++k) {
        const int n = order == 0 ? k : 1 - k;
        const RobotStart& r = *R[n];
        const std::vector<Pose2> from{dock(car_to, sides[n]), predock(car_to, sides[n])};
        run(Part::Return, r.id, predock(car_to, sides[n]), r.home, rshape, I.robot_lat.get(), false,
            keep_out(ctx_ret, rshape, from, !park), {dock(car_to, sides[n])}, {}, keep_out(ins_ret, rshape, from, !park),
            rlim, T2, inf, own_ret, ret[n], st, why, !quick);
        if (!ret[n] || own_ret.commit({Reservation{req.job_id, r.id + " return", ret[n]->traj, rfp, T2, inf}})) {
          ok = false;
          if (order == 0 || failed.empty()) failed = r.id;
        }
      }
      if (st == Status::Timeout) return fail(Part::Return, failed);
      if (!ok && order == 0) out.segments.resize(seg_mark);
    }
    if (!ok) return fail(Part::Return, failed);
    return std::nullopt;
  };

  // The quick pass over both assignments, then the thorough pass. A transport failure does
  // not depend on the assignment and ends the search; so does the deadline. The failure
  // reported is the thorough pass's on the preferred assignment.
  std::optional<Failure> failure;
  bool found = false;
  // (The quick pass is the roadmap planner's: the baselines and the reference have no
  // expansion cap to lift and would only repeat themselves.)
  for (int pass = I.opt.method == Method::Lattice ? 0 : 1; pass < 2 && !found; ++pass) {
    for (int a = 0; a < 2 && !found; ++a) {
      sides[0] = a == 0 ? best_side0 : -best_side0;
      sides[1] = -sides[0];
      auto f = attempt(pass == 0);
      if (std::getenv("ICART_PLANNER_DEBUG"))
        std::fprintf(stderr, "job %s: %s pass, %s assignment: %s\n", req.job_id.c_str(), pass == 0 ? "quick" : "thorough",
                     a == 0 ? "preferred" : "other", f ? f->why.c_str() : "found");
      if (!f) {
        found = true;
        break;
      }
      if (f->status == Status::Timeout || f->part == Part::Transport) {
        out.segments = f->segments;
        return finish(f->status, f->part, f->robot, f->why);
      }
      if (pass == 1 && !failure) failure = std::move(f);
    }
  }
  if (!found) {
    out.segments = failure->segments;
    return finish(failure->status, failure->part, failure->robot, failure->why);
  }
  if (Clock::now() >= req.deadline) return finish(Status::Timeout, Part::Return, R[1]->id, "deadline reached");

  // Assemble the plan.
  const double T1s = tr->traj.start_time();
  out.transport = tr->traj;
  out.transport_path = tr->path;
  for (int n = 0; n < 2; ++n) {
    auto& rp = out.robots[rix[static_cast<std::size_t>(n)]];  // the request's order
    rp.robot_id = R[n]->id;
    rp.side = sides[n];
    rp.dock_offset = {0, sides[n] * off, 0};
    rp.approach = app[n]->traj;
    rp.approach_path = app[n]->path;
    rp.docked = attached(tr->traj, rp.dock_offset);
    rp.ret = ret[n]->traj;
    rp.return_path = ret[n]->path;
  }
  for (const auto& rp : out.robots)
    out.reservations.push_back({req.job_id, rp.robot_id + " approach", rp.approach, rfp, req.start_time, T1s});
  const double T1 = std::max(app[0]->traj.end_time(), app[1]->traj.end_time());
  out.reservations.push_back({req.job_id, "transport", tr->traj, footprint_of(asm_shape), T1, T2});
  for (int i = 0; i < 2; ++i) {
    const auto& rp = out.robots[static_cast<std::size_t>(i)];
    out.reservations.push_back({req.job_id, rp.robot_id + " return", rp.ret, rfp, T2, std::numeric_limits<double>::infinity()});
  }
  out.reservations.push_back({req.job_id, car_label, standing(car_to, T2, dt), footprint_of(Shape::car(car)), T2,
                              std::numeric_limits<double>::infinity()});
  return finish(Status::Found, Part::None, "", "");
}

}  // namespace icart::planner
