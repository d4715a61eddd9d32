#include "engine.hpp"

#include "plan_view.hpp"

#include <boost/asio/post.hpp>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

namespace icart::server {
namespace asio = boost::asio;
using api::JobKind;
using api::JobState;
namespace rp = api::robot;

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
std::string error_body(int status, const char* code, const std::string& field,
                       const std::string& msg) {
  return api::encode(api::ApiError{status, code, field, msg});
}
double dist(const api::Pose2& a, const api::Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }
std::string metres(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.2f", v);
  return b;
}
std::string kilograms(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.0f kg", v);
  return b;
}
/// The car with its mass: the declared one, or (0: not declared, or a job
/// recorded before masses were) the one assumed from its size.
api::CarDims with_mass(api::CarDims c) {
  if (!(c.mass_kg > 0)) c.mass_kg = layout::nominal_car_mass_kg(c.length_m, c.width_m);
  return c;
}

std::optional<rp::StepKind> step_for(JobState s) {
  switch (s) {
    case JobState::approaching: return rp::StepKind::approach;
    case JobState::docking: return rp::StepKind::dock;
    case JobState::lifting: return rp::StepKind::lift;
    case JobState::transporting: return rp::StepKind::transport;
    case JobState::lowering: return rp::StepKind::lower;
    case JobState::returning: return rp::StepKind::ret;
    default: return std::nullopt;
  }
}
/// Index of a motion stage for progress (approaching = 0 .. returning = 5).
int stage_index(JobState s) {
  return static_cast<int>(s) - static_cast<int>(JobState::approaching);
}
bool robots_moving(JobState s) {
  return s != JobState::queued && s != JobState::planning && !api::is_terminal(s);
}
}  // namespace

std::string_view to_string(PlanOutput::Status s) {
  switch (s) {
    case PlanOutput::Status::ok: return "ok";
    case PlanOutput::Status::no_path: return "no_path";
    case PlanOutput::Status::timeout: return "timeout";
    case PlanOutput::Status::invalid_input: return "invalid_input";
    case PlanOutput::Status::blocked: return "blocked";
  }
  return "invalid_input";
}

Engine::Engine(asio::io_context& io, db::Store& store, const GarageModel& garage,
               JobPlanner& planner, EventHub& hub, Metrics& metrics, JobCache& cache,
               EngineOptions options)
    : io_(io),
      strand_(asio::make_strand(io)),
      store_(store),
      garage_(garage),
      planner_(planner),
      hub_(hub),
      metrics_(metrics),
      cache_(cache),
      opt_(options) {
  for (const auto& r : garage_.robots) {
    RobotRt rt;
    rt.view.id = r.id;
    rt.view.pose = r.home;
    robots_.emplace(r.id, std::move(rt));
  }
}

Engine::~Engine() { stop(); }

void Engine::start() {
  recover();
  // The planner learns which slots hold cars.
  for (const auto& slot : store_.slots()) {
    if (slot.state != api::SlotState::occupied || slot.plate.empty()) continue;
    auto v = store_.vehicle(slot.plate);
    if (v) planner_parked(slot.id, v->car);
  }
  running_ = true;
  committer_ = std::thread([this] { committer_loop(); });
  asio::post(strand_, [this] { schedule(); });
}

void Engine::stop() {
  {
    std::lock_guard lk(qmu_);
    if (stopping_) return;
    stopping_ = true;
  }
  qcv_.notify_all();
  if (committer_.joinable()) committer_.join();
  planner_pool_.join();
  running_ = false;
}

std::size_t Engine::pending_submissions() const {
  std::lock_guard lk(qmu_);
  return queue_.size();
}

// ------------------------------------------------------------ admission

void Engine::submit(api::JobRequest q, Reply reply) {
  // Checks against the garage's fixed geometry need no transaction.
  if (q.kind == JobKind::park) {
    const auto* bay = garage_.bay(q.bay);
    if (!bay) {
      ++metrics_.jobs_rejected;
      return reply(422, error_body(422, "unknown_bay", "entry_bay", "no bay '" + q.bay + "'"));
    }
    if (bay->kind == "exit") {
      ++metrics_.jobs_rejected;
      return reply(422, error_body(422, "wrong_bay_kind", "entry_bay", "'" + q.bay + "' is an exit bay"));
    }
    if (!garage_.carriable(q.car)) {
      ++metrics_.jobs_rejected;
      return reply(422, error_body(422, "car_too_large", "car",
                                   "the car is larger than the robots can carry (at most " +
                                       metres(garage_.layout.max_car.length) + " x " +
                                       metres(garage_.layout.max_car.width) + " m)"));
    }
    const bool declared = q.car.mass_kg > 0;
    q.car = with_mass(q.car);
    if (q.car.mass_kg > garage_.layout.max_car.mass_kg) {
      ++metrics_.jobs_rejected;
      return reply(422, error_body(422, "car_too_heavy", "car.mass_kg",
                                   "the car (" + kilograms(q.car.mass_kg) + (declared ? "" : ", assumed from its size") +
                                       ") is heavier than the garage takes (at most " +
                                       kilograms(garage_.layout.max_car.mass_kg) + ")"));
    }
    if (q.slot) {
      const auto* s = garage_.slot(*q.slot);
      if (!s) {
        ++metrics_.jobs_rejected;
        return reply(422, error_body(422, "unknown_slot", "slot", "no slot '" + *q.slot + "'"));
      }
      if (!garage_.fits(*s, q.car)) {
        ++metrics_.jobs_rejected;
        return reply(422, error_body(422, "car_too_large", "car",
                                     "the car does not fit slot '" + *q.slot + "'"));
      }
    } else if (std::none_of(garage_.slots.begin(), garage_.slots.end(),
                            [&](const db::SlotRow& s) { return garage_.fits(s, q.car); })) {
      ++metrics_.jobs_rejected;
      return reply(422, error_body(422, "car_too_large", "car", "no slot of this garage fits the car"));
    }
  } else {
    const auto* bay = garage_.bay(q.bay);
    if (!bay) {
      ++metrics_.jobs_rejected;
      return reply(422, error_body(422, "unknown_bay", "exit_bay", "no bay '" + q.bay + "'"));
    }
    if (bay->kind == "entry") {
      ++metrics_.jobs_rejected;
      return reply(422, error_body(422, "wrong_bay_kind", "exit_bay", "'" + q.bay + "' is an entry bay"));
    }
  }
  {
    std::lock_guard lk(qmu_);
    if (stopping_) return reply(503, error_body(503, "shutting_down", "", "server is shutting down"));
    if (queue_.size() >= opt_.max_pending) {
      return reply(503, error_body(503, "overloaded", "", "too many submissions waiting"));
    }
    queue_.push_back(Pending{std::move(q), std::move(reply)});
  }
  qcv_.notify_one();
}

void Engine::committer_loop() {
  for (;;) {
    std::vector<Pending> batch;
    bool last = false;
    {
      std::unique_lock lk(qmu_);
      qcv_.wait(lk, [&] { return stopping_ || !queue_.empty(); });
      last = stopping_;
      if (queue_.size() <= opt_.max_batch) {
        batch.swap(queue_);
      } else {
        batch.assign(std::make_move_iterator(queue_.begin()),
                     std::make_move_iterator(queue_.begin() + static_cast<long>(opt_.max_batch)));
        queue_.erase(queue_.begin(), queue_.begin() + static_cast<long>(opt_.max_batch));
      }
    }
    if (!batch.empty()) commit_batch(batch);
    if (last) {
      std::vector<Pending> rest;
      {
        std::lock_guard lk(qmu_);
        rest.swap(queue_);
      }
      for (auto& p : rest) p.reply(503, error_body(503, "shutting_down", "", "server is shutting down"));
      return;
    }
  }
}

namespace {
/// The refusals decided by the car's record alone: a park of a car already in
/// the garage, a retrieve of one that is not there or is busy.
bool refused_by_vehicle(const api::JobRequest& q, const std::optional<api::VehicleView>& v, int& status,
                        std::string& body) {
  if (q.kind == JobKind::park) {
    if (v && v->state != api::VehicleState::retrieved) {
      status = 409;
      body = error_body(409, "plate_in_garage", "plate",
                        "car " + q.plate + " is already in the garage (" + std::string(api::to_string(v->state)) + ")");
      return true;
    }
    return false;
  }
  if (!v || v->state == api::VehicleState::retrieved) {
    status = 404;
    body = error_body(404, "vehicle_not_found", "plate", "car " + q.plate + " is not in the garage");
    return true;
  }
  if (v->state != api::VehicleState::parked) {
    status = 409;
    body = error_body(409, "vehicle_busy", "plate", "car " + q.plate + " is " + std::string(api::to_string(v->state)));
    return true;
  }
  return false;
}
}  // namespace

bool Engine::admit_one(db::Tx& tx, const api::JobRequest& q, api::JobView& j, int& status,
                       std::string& body) {
  j = api::JobView{};
  j.kind = q.kind;
  j.plate = q.plate;
  j.bay = q.bay;
  auto v = tx.vehicle(q.plate);
  if (refused_by_vehicle(q, v, status, body)) return false;
  if (q.kind == JobKind::park) {
    if (q.slot) {
      auto s = tx.slot(*q.slot);
      if (!s || s->state != api::SlotState::free || tx.active_job_for_slot(*q.slot) != 0) {
        status = 409;
        body = error_body(409, "slot_occupied", "slot", "slot '" + *q.slot + "' is not free");
        return false;
      }
      j.slot = *q.slot;
    }
    j.car = q.car;
    j.id = tx.insert_job(j);
    tx.put_vehicle({q.plate, api::VehicleState::parking, "", q.car, j.id, 0});
  } else {
    j.slot = v->slot;
    j.car = v->car;
    j.id = tx.insert_job(j);
    auto nv = *v;
    nv.state = api::VehicleState::retrieving;
    nv.job_id = j.id;
    tx.put_vehicle(nv);
  }
  j.state = JobState::queued;
  j.created_ms = j.updated_ms = db::now_ms();
  status = 201;
  body = api::encode(j);
  return true;
}

void Engine::commit_batch(std::vector<Pending>& all) {
  // Refusals that the car's committed record decides are answered from a
  // read, without waiting for the write connection: other writers (the
  // engine, the telemetry of transports) hold it for an fsync each, and a
  // loaded machine once left such refusals unanswered for more than 30 s.
  // Only this thread admits jobs, so a car absent or busy now stays so until
  // a later batch; a park earlier in this batch is not committed yet, and
  // what follows it for the same plate is decided in the transaction.
  // One read for the whole batch: a read per item would take the read
  // connection thousands of times in a row and keep API reads waiting.
  std::vector<Pending> batch;
  batch.reserve(all.size());
  std::vector<std::optional<api::VehicleView>> known;
  try {
    std::vector<std::string> plates;
    plates.reserve(all.size());
    for (const auto& p : all) plates.push_back(p.req.plate);
    known = store_.vehicles(plates);
  } catch (const std::exception&) {
    known.clear();  // everything is decided in the transaction
  }
  std::set<std::string> parks_in_batch;
  std::size_t refused_early = 0;
  for (std::size_t i = 0; i < all.size(); ++i) {
    auto& p = all[i];
    int st = 0;
    std::string b;
    if (i < known.size() && !parks_in_batch.count(p.req.plate) && refused_by_vehicle(p.req, known[i], st, b)) {
      ++refused_early;
      p.reply(st, std::move(b));
      continue;
    }
    if (p.req.kind == JobKind::park) parks_in_batch.insert(p.req.plate);
    batch.push_back(std::move(p));
  }
  metrics_.jobs_rejected += refused_early;
  metrics_.commit_batch_items += refused_early;
  if (batch.empty()) return;
  std::vector<int> status(batch.size(), 500);
  std::vector<std::string> body(batch.size());
  std::vector<api::JobView> admitted;
  try {
    store_.write([&](db::Tx& tx) {
      admitted.clear();
      for (std::size_t i = 0; i < batch.size(); ++i) {
        api::JobView j;
        tx.savepoint();
        try {
          if (admit_one(tx, batch[i].req, j, status[i], body[i])) admitted.push_back(j);
          tx.release_savepoint();
        } catch (const db::StoreError& e) {
          tx.rollback_savepoint();
          status[i] = 500;
          body[i] = error_body(500, "store_error", "", e.what());
        }
      }
    });
  } catch (const std::exception& e) {
    spdlog::error("group commit of {} submissions failed: {}", batch.size(), e.what());
    for (std::size_t i = 0; i < batch.size(); ++i) {
      batch[i].reply(503, error_body(503, "store_unavailable", "", "the job was not stored; retry"));
    }
    return;
  }
  ++metrics_.commit_batches;
  metrics_.commit_batch_items += batch.size();
  metrics_.jobs_submitted += admitted.size();
  metrics_.jobs_rejected += batch.size() - admitted.size();
  // Durable now. Hand the new jobs to the strand before answering, so any
  // later call about them (a cancel) reaches the strand after they do.
  if (!admitted.empty()) {
    asio::post(strand_, [this, a = std::move(admitted)]() mutable { on_admitted(std::move(a)); });
  }
  for (std::size_t i = 0; i < batch.size(); ++i) batch[i].reply(status[i], std::move(body[i]));
}

void Engine::on_admitted(std::vector<api::JobView> jobs) {
  for (auto& j : jobs) {
    JobRt rt;
    rt.view = j;
    (j.kind == JobKind::retrieve ? retrieve_q_ : park_q_).push_back(j.id);
    publish_job(rt);
    active_.emplace(j.id, std::move(rt));
  }
  schedule();
}

// ------------------------------------------------------------ scheduler

void Engine::schedule() {
  if (stopping_ || planning_busy_) return;
  // Drop ids that left the queued state (cancelled) from the queue fronts.
  auto clean = [&](std::deque<std::int64_t>& q) {
    while (!q.empty()) {
      auto it = active_.find(q.front());
      if (it != active_.end() && it->second.view.state == JobState::queued) break;
      q.pop_front();
    }
  };
  clean(retrieve_q_);
  clean(park_q_);
  if (retrieve_q_.empty() && park_q_.empty()) return;

  // The first job of each queue that may be planned now: queued, not backing
  // off after a blocked plan, and (a retrieve) not waiting for its exit bay.
  // A retrieve waits while another unfinished retrieve delivers to its exit
  // bay: that car stands there (reserved for good) until its job is done, so
  // planning now could only fail ("the transport: its goal is blocked").
  const auto now = std::chrono::steady_clock::now();
  std::optional<std::chrono::steady_clock::time_point> next_retry;
  auto pick = [&](std::deque<std::int64_t>& q) {
    for (auto it = q.begin(); it != q.end(); ++it) {
      const auto jt = active_.find(*it);
      if (jt == active_.end() || jt->second.view.state != JobState::queued) continue;
      if (jt->second.not_before > now) {
        if (!next_retry || jt->second.not_before < *next_retry) next_retry = jt->second.not_before;
        continue;
      }
      if (exit_bay_busy(jt->second)) continue;  // schedule() runs again when a job ends
      return it;
    }
    return q.end();
  };
  const auto ri = pick(retrieve_q_), pi = pick(park_q_);
  if (next_retry) {
    retry_timer_.expires_at(*next_retry);
    retry_timer_.async_wait([this](const boost::system::error_code& ec) {
      if (!ec) schedule();
    });
  }
  if (ri == retrieve_q_.end() && pi == park_q_.end()) return;

  std::vector<std::string> idle;
  {
    std::lock_guard lk(rmu_);
    for (auto& [id, r] : robots_) {
      if (r.view.status == api::RobotStatus::idle && r.link && r.view.job_id == 0) idle.push_back(id);
    }
  }
  if (idle.size() < 2) return;

  // A waiting retrieve goes before a waiting park, unless the oldest park has
  // waited longer than park_max_wait (so parks are never starved).
  std::deque<std::int64_t>* q = &retrieve_q_;
  auto pos = ri;
  if (ri == retrieve_q_.end() ||
      (pi != park_q_.end() && db::now_ms() - active_.at(*pi).view.created_ms > opt_.park_max_wait.count())) {
    q = &park_q_;
    pos = pi;
  }
  JobRt& j = active_.at(*pos);

  // The car's pose now.
  api::Pose2 car_at;
  if (j.view.kind == JobKind::park) car_at = garage_.bay(j.view.bay)->pose;
  else car_at = garage_.slot(j.view.slot) ? garage_.slot(j.view.slot)->pose : api::Pose2{};

  // Pair: the idle pair nearest the car.
  std::string leader, follower;
  {
    std::lock_guard lk(rmu_);
    auto d = [&](const std::string& id) { return dist(robots_.at(id).view.pose, car_at); };
    auto is_idle = [&](const std::string& id) {
      return std::find(idle.begin(), idle.end(), id) != idle.end();
    };
    double best = kInf;
    if (!garage_.pairs.empty()) {
      for (const auto& [a, b] : garage_.pairs) {
        if (!is_idle(a) || !is_idle(b)) continue;
        const double s = d(a) + d(b);
        if (s < best) {
          best = s;
          leader = d(a) <= d(b) ? a : b;
          follower = leader == a ? b : a;
        }
      }
    } else {
      std::sort(idle.begin(), idle.end(), [&](auto& x, auto& y) { return d(x) < d(y); });
      leader = idle[0];
      follower = idle[1];
    }
  }
  if (leader.empty()) return;  // no complete idle pair

  // Slot: the requested one, or the nearest free slot that fits.
  std::string slot = j.view.slot;
  if (j.view.kind == JobKind::park && slot.empty()) {
    std::set<std::string> claimed;
    for (const auto& [id, other] : active_) {
      if (!other.view.slot.empty()) claimed.insert(other.view.slot);
    }
    double best = kInf;
    for (const auto& s : store_.slots()) {
      if (s.state != api::SlotState::free || claimed.count(s.id)) continue;
      const auto* geo = garage_.slot(s.id);
      if (!geo || !garage_.fits(*geo, j.view.car)) continue;
      const double dd = dist(geo->pose, car_at);
      if (dd < best) {
        best = dd;
        slot = s.id;
      }
    }
    if (slot.empty()) {
      q->erase(pos);
      end_job(j, JobState::failed, "no free slot fits the car", "");
      asio::post(strand_, [this] { schedule(); });
      return;
    }
  }
  q->erase(pos);
  start_planning(j, slot, leader, follower);
}

bool Engine::exit_bay_busy(const JobRt& j) const {
  if (j.view.kind != JobKind::retrieve) return false;
  for (const auto& [oid, other] : active_)
    if (oid != j.view.id && other.view.kind == JobKind::retrieve && other.view.bay == j.view.bay &&
        other.view.state != JobState::queued)
      return true;
  return false;
}

void Engine::start_planning(JobRt& j, const std::string& slot, const std::string& leader,
                            const std::string& follower) {
  const bool park = j.view.kind == JobKind::park;
  const std::int64_t id = j.view.id;
  const std::string plate = j.view.plate;
  const bool ok = transition(j, JobState::planning, "", [&](db::Tx& tx) {
    tx.set_job_assignment(id, slot, leader, follower);
    if (park) tx.set_slot(slot, api::SlotState::reserved, plate, id);
  });
  if (!ok) return;
  j.view.slot = slot;
  j.view.leader = leader;
  j.view.follower = follower;
  PlanInput in;
  in.job_id = id;
  in.kind = j.view.kind;
  in.car = j.view.car;
  in.slot_id = slot;
  in.bay_id = j.view.bay;
  in.leader_id = leader;
  in.follower_id = follower;
  // The robots may leave once their first step can reach them (its start lead).
  in.start_time_s = earliest_start();
  const auto* s = garage_.slot(slot);
  const auto bay = garage_.bay(j.view.bay)->pose;
  in.car_pickup = park ? bay : retrieve_pickup(j.view.plate, slot, s->pose);
  in.car_dropoff = park ? s->pose : bay;
  {
    std::lock_guard lk(rmu_);
    for (auto* r : {&robots_.at(leader), &robots_.at(follower)}) {
      r->view.status = api::RobotStatus::busy;
      r->view.job_id = id;
      r->view.role = r->view.id == leader ? "leader" : "follower";
    }
    in.leader_start = robots_.at(leader).view.pose;
    in.follower_start = robots_.at(follower).view.pose;
    for (const auto& [rid, r] : robots_) {
      if (rid != leader && rid != follower && r.view.job_id == 0) in.standing_robots.push_back(r.view.pose);
    }
    for (const auto& [car_plate, c] : stranded_) in.extra_cars.push_back(CarObstacle{c.car, c.pose});
    // The cars of other parks still stand in their entry bays (queued, or
    // their pair not yet under them): no reservation holds them there (a
    // job reserves its car only from the transport on), so without this
    // other pairs' plans drive through them.
    for (const auto& [oid, other] : active_) {
      if (oid == id || other.view.kind != JobKind::park) continue;
      const auto st = other.view.state;
      if (st != JobState::queued && st != JobState::planning && st != JobState::approaching && st != JobState::docking)
        continue;
      if (const auto* b = garage_.bay(other.view.bay)) in.waiting_cars.push_back(CarObstacle{other.view.car, b->pose});
    }
    publish_robot(robots_.at(leader));
    publish_robot(robots_.at(follower));
  }
  in.leader_home = garage_.robot(leader)->home;
  in.follower_home = garage_.robot(follower)->home;
  in.time_limit_s = opt_.plan_time_limit_s;
  planning_busy_ = true;
  publish_job(j);
  asio::post(planner_pool_, [this, in] {
    PlanOutput out;
    try {
      out = planner_.plan(in);
    } catch (const std::exception& e) {
      out.status = PlanOutput::Status::invalid_input;
      out.reason = e.what();
    }
    asio::post(strand_, [this, id = in.job_id, out = std::move(out)]() mutable {
      on_planned(id, std::move(out));
    });
  });
}

void Engine::on_planned(std::int64_t id, PlanOutput out) {
  planning_busy_ = false;
  auto it = active_.find(id);
  if (it == active_.end() || it->second.view.state != JobState::planning) {
    // Cancelled, failed or re-queued while planning: free what the plan reserved.
    if (out.status == PlanOutput::Status::ok) planner_release(id);
    schedule();
    return;
  }
  JobRt& j = it->second;
  if (out.status == PlanOutput::Status::blocked) {
    on_blocked(j, out);
    schedule();
    return;
  }
  if (out.status != PlanOutput::Status::ok) {
    ++metrics_.plans_failed;
    end_job(j, JobState::failed,
            "planning failed (" + std::string(to_string(out.status)) + "): " + out.reason, "");
    schedule();
    return;
  }
  ++metrics_.plans_ok;
  // Both robots must still be with us.
  std::shared_ptr<RobotLink> ll, fl;
  std::string la, fa;
  {
    std::lock_guard lk(rmu_);
    ll = robots_.at(j.view.leader).link;
    fl = robots_.at(j.view.follower).link;
    la = robots_.at(j.view.leader).link_address;
    fa = robots_.at(j.view.follower).link_address;
  }
  if (!ll || !fl) {
    planner_release(id);
    requeue(j, "a robot of the pair went away during planning; re-planning");
    schedule();
    return;
  }
  j.plan = std::move(out);
  if (!transition(j, JobState::approaching, "")) return;
  ll->send(rp::RoleAssign{id, rp::Role::leader, j.view.follower, fa});
  fl->send(rp::RoleAssign{id, rp::Role::follower, j.view.leader, la});
  dispatch_step(j);
  schedule();
}

void Engine::on_blocked(JobRt& j, const PlanOutput& out) {
  ++metrics_.plans_blocked;
  const auto now = std::chrono::steady_clock::now();
  if (j.blocked_plans++ == 0) j.first_blocked = now;
  const auto waited = std::chrono::duration_cast<std::chrono::milliseconds>(now - j.first_blocked);
  if (j.blocked_plans >= opt_.replan_max_tries || waited >= opt_.replan_max_wait) {
    ++metrics_.plans_failed;
    end_job(j, JobState::failed,
            "planning failed (blocked): other jobs held the way at each of " + std::to_string(j.blocked_plans) +
                " plans over " + std::to_string(waited.count() / 1000) + " s; last: " + out.reason,
            "");
    return;
  }
  // Back off: the first wait, doubled each time, bounded; another job's end
  // (its reservations released) or lift (its waiting car gone) cuts it short.
  auto backoff = opt_.replan_backoff;
  for (int k = 1; k < j.blocked_plans && backoff < opt_.replan_backoff_max; ++k) backoff *= 2;
  backoff = std::min(backoff, opt_.replan_backoff_max);
  requeue(j, "blocked by other jobs (" + out.reason + "); waiting to plan again (plan " +
                 std::to_string(j.blocked_plans) + " of at most " + std::to_string(opt_.replan_max_tries) + ")");
  j.not_before = now + backoff;
}

void Engine::wake_blocked() {
  const auto now = std::chrono::steady_clock::now();
  bool any = false;
  for (auto& [id, j] : active_) {
    if (j.view.state == JobState::queued && j.not_before > now) {
      j.not_before = now;
      any = true;
    }
  }
  if (any) asio::post(strand_, [this] { schedule(); });
}

// ------------------------------------------------------------ step timing
//
// The plan is on one clock (plan_now()): every sample time of every job is an
// instant on it, and other pairs' reservations assume those instants. A step
// has a planned instant T (the step's start on that clock, common to both
// robots) and the robots' trajectories are sent relative to T, so a robot the
// planner made wait (its first sample after T) still waits, by the same amount
// relative to its partner.
//
// A step can only go out when the previous one has completed, and robots
// finish a little after their planned end. Lift and lower have no instant of
// their own: they go out at once, within the time the plan keeps for them
// before the transport and before the returns. So a job may fall behind its
// plan: its delay D (s) only grows, and every later step starts at T + D (the
// whole remainder of the job shifted as one).
// When D grows by more than kRetimeTolerance the engine asks the planner to
// re-time the job's remaining reservations (JobPlanner::retime): the planner
// moves them by D, or by more if that is what keeps them clear of every other
// job's (the robots stand where they are meanwhile, and that standing is
// reserved too); the step then starts at T + that delay. If the planner finds
// no clear delay (another job's motion is in the way of every one it tries)
// the step is held: the robots stay at rest where the last step left them,
// and the engine asks again every kHeldRetry until a delay is clear (the
// other job moves on meanwhile), counted in icart_steps_held_total. A late
// step never goes out into motion the planner has not re-timed: in the 3-pair
// run a return that went out 73 s late, unreserved, met another pair's
// transport. Without a planner that can re-time at all, the late step goes
// out at T + D and is counted (icart_steps_late_unreserved_total) and logged.
namespace {
constexpr double kRetimeTolerance = 0.1;  ///< s: what the reservations' 0.15 m margin covers at 1.5 m/s
constexpr auto kHeldRetry = std::chrono::milliseconds(500);  ///< wall time between re-timings of a held step
}

double Engine::planned_instant(const JobRt& j, rp::StepKind kind) const {
  const PlanOutput& p = *j.plan;
  auto first = [](const std::vector<rp::Sample>& v) { return v.empty() ? kInf : v.front().t; };
  auto firstmax = [](const std::vector<rp::Sample>& a, const std::vector<rp::Sample>& b) {
    const double x = a.empty() ? -kInf : a.front().t, y = b.empty() ? -kInf : b.front().t;
    return std::isfinite(std::max(x, y)) ? std::max(x, y) : kInf;
  };
  switch (kind) {
    // Both robots may leave from T; one the planner makes wait starts later.
    case rp::StepKind::approach: return std::min(first(p.leader_approach), first(p.follower_approach));
    // The step can only start once both stand at their pre-dock poses: T is
    // the later of the two planned dock starts (the planner has both start
    // together, the robot that gets there first waiting at its pre-dock pose;
    // one still a sample early docks at once, see send_step).
    case rp::StepKind::dock: return firstmax(p.leader_dock, p.follower_dock);
    // Lift and lower go out as soon as the step before has completed: the
    // plan keeps time for them (PlannerOptions::lift_s between the docks' end
    // and the transport's start, lower_s between its end and the returns'),
    // so the transport and the returns, timed by the plan, start on time if
    // they took no longer than that.
    case rp::StepKind::lift: return kInf;
    case rp::StepKind::transport: return first(p.transport);
    case rp::StepKind::lower: return kInf;
    case rp::StepKind::ret: return std::min(first(p.leader_return), first(p.follower_return));
  }
  return kInf;
}

void Engine::dispatch_step(JobRt& j) {
  const auto kind = step_for(j.view.state);
  if (!kind || !j.plan) return;
  j.step_id = std::to_string(j.view.id) + ":" + std::string(rp::to_string(*kind));
  j.waiting = {j.view.leader, j.view.follower};
  j.sent_to.clear();
  j.fraction.clear();
  j.retimes = 0;
  j.held_tries = 0;
  double t = planned_instant(j, *kind);
  if (!std::isfinite(t)) t = earliest_start() - j.delay_s;  // not timed by the plan: as soon as it can go
  j.step_t0 = t;
  time_step(j);
}

double Engine::earliest_start() const {
  // On the robots' clock the step is sent at once and carries its start: give
  // the agents time to receive it before that instant (in lockstep simulated
  // time runs many times faster than the wall clock).
  return plan_now() + (opt_.robot_clock ? opt_.start_lead_s : 0.0);
}

void Engine::time_step(JobRt& j) {
  if (!opt_.dispatch_at_plan_time) {  // test robots / one pair: as soon as possible
    j.step_start = plan_now();
    send_step(j.view.id, j.step_id);
    return;
  }
  const double behind = earliest_start() - j.step_t0;
  if ((behind > j.reserved_delay_s + kRetimeTolerance && j.retimes < 3) || j.held_tries > 0) {
    const double was = j.reserved_delay_s;
    j.delay_s = std::max(j.delay_s, behind);
    ++j.retimes;
    if (j.held_tries == 0) {
      ++metrics_.steps_late;
      spdlog::info("job {} step {}: {:.2f} s behind its plan (was {:.2f} s); re-timing its reservations",
                   j.view.id, j.step_id, j.delay_s, was);
    }
    // The planner thread re-times the job's remaining reservations; the step
    // goes out when it answers (the robots are at rest until then).
    asio::post(planner_pool_, [this, id = j.view.id, step = j.step_id, from = j.step_t0, d = j.delay_s] {
      Retimed got;
      try {
        got = planner_.retime(id, from, d);
      } catch (const std::exception& e) {
        got.status = Retimed::Status::blocked;
        got.reason = e.what();
      }
      asio::post(strand_, [this, id, step, d, got] {
        auto it = active_.find(id);
        if (it == active_.end() || it->second.step_id != step) return;
        JobRt& jj = it->second;
        switch (got.status) {
          case Retimed::Status::retimed:
            if (jj.held_tries > 0)
              spdlog::info("job {} step {}: the way is clear after {} tries; it goes {:.2f} s behind its plan", id,
                           step, jj.held_tries, got.delay_s);
            else if (got.delay_s > d + 1e-9)
              spdlog::info("job {}: reservations re-timed by {:.2f} s (waits {:.2f} s more)", id, got.delay_s,
                           got.delay_s - d);
            jj.held_tries = 0;
            jj.reserved_delay_s = std::max(jj.reserved_delay_s, got.delay_s);
            jj.delay_s = std::max(jj.delay_s, got.delay_s);
            break;
          case Retimed::Status::blocked:
            // Held at rest; asked again after kHeldRetry (see above).
            if (jj.held_tries == 0) ++metrics_.steps_held;
            if (jj.held_tries % 20 == 0)
              spdlog::warn("job {} step {}: held, {:.2f} s behind its plan: {}", id, step, d, got.reason);
            ++jj.held_tries;
            jj.step_timer = std::make_shared<asio::steady_timer>(strand_);
            jj.step_timer->expires_after(kHeldRetry);
            jj.step_timer->async_wait([this, id, step](const boost::system::error_code& ec) {
              auto again = active_.find(id);
              if (ec || again == active_.end() || again->second.step_id != step) return;
              time_step(again->second);
            });
            return;
          case Retimed::Status::unsupported:
            jj.reserved_delay_s = std::max(jj.reserved_delay_s, d);
            ++metrics_.steps_late_unreserved;
            spdlog::warn("job {} step {}: runs {:.2f} s behind its plan; the planner did not re-time its reservations",
                         id, step, d);
            break;
        }
        time_step(jj);  // the clock went on meanwhile: it may need re-timing again
      });
    });
    return;
  }
  j.delay_s = std::max(j.delay_s, behind);
  j.step_start = j.step_t0 + j.delay_s;
  const double wait = j.step_start - plan_now();
  if (opt_.robot_clock || wait <= 0.002) {
    send_step(j.view.id, j.step_id);  // robot clock: the agents hold until start_s
    return;
  }
  j.step_timer = std::make_shared<asio::steady_timer>(strand_);
  j.step_timer->expires_after(std::chrono::microseconds(static_cast<std::int64_t>(wait * 1e6)));
  j.step_timer->async_wait([this, id = j.view.id, step = j.step_id](const boost::system::error_code& ec) {
    if (!ec) send_step(id, step);
  });
}

void Engine::send_step(std::int64_t id, const std::string& step_id) {
  auto it = active_.find(id);
  if (it == active_.end() || it->second.step_id != step_id || !it->second.plan) return;
  JobRt& j = it->second;
  const auto kind = step_for(j.view.state);
  if (!kind) return;
  const PlanOutput& p = *j.plan;
  auto traj = [&](rp::Role role) -> const std::vector<rp::Sample>& {
    static const std::vector<rp::Sample> none;
    const bool lead = role == rp::Role::leader;
    switch (*kind) {
      case rp::StepKind::approach: return lead ? p.leader_approach : p.follower_approach;
      case rp::StepKind::dock: return lead ? p.leader_dock : p.follower_dock;
      case rp::StepKind::transport: return lead ? p.transport : none;
      case rp::StepKind::ret: return lead ? p.leader_return : p.follower_return;
      default: return none;
    }
  };
  std::lock_guard lk(rmu_);
  for (const auto& [rid, role] :
       {std::pair{j.view.leader, rp::Role::leader}, std::pair{j.view.follower, rp::Role::follower}}) {
    auto& r = robots_.at(rid);
    if (!r.link) continue;
    rp::StepAssign a{j.view.id, j.step_id, *kind, role, traj(role),
                     role == rp::Role::leader ? p.leader_dock_offset : p.follower_dock_offset, -1,
                     with_mass(j.view.car)};
    // Times relative to the step's planned instant, the same for both robots,
    // so a planned wait at the head of a trajectory is kept.
    double shift = j.step_t0;
    // Only a dock can begin before its instant (the robot that reached its
    // pre-dock pose first was held there by the step boundary): it docks now.
    if (!a.trajectory.empty() && a.trajectory.front().t < shift) shift = a.trajectory.front().t;
    for (auto& smp : a.trajectory) smp.t -= shift;
    if (opt_.robot_clock && opt_.dispatch_at_plan_time) a.start_s = j.step_start;
    r.link->send(a);
    j.sent_to.insert(rid);
  }
}

double Engine::plan_now() const {
  if (opt_.robot_clock) return robot_clock_s_;
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - epoch_).count();
}

void Engine::advance_robot_clock(double t) {
  if (opt_.robot_clock && t > robot_clock_s_) robot_clock_s_ = t;
}

void Engine::planner_release(std::int64_t id) {
  asio::post(planner_pool_, [this, id] {
    try {
      planner_.release(id);
    } catch (const std::exception& e) {
      spdlog::warn("planner release of job {}: {}", id, e.what());
    }
  });
  // A plan posted from now on sees the table without this job's reservations.
  wake_blocked();
}

void Engine::planner_parked(const std::string& slot, std::optional<api::CarDims> car) {
  asio::post(planner_pool_, [this, slot, car] {
    try {
      planner_.set_parked(slot, car);
    } catch (const std::exception& e) {
      spdlog::warn("planner: slot {}: {}", slot, e.what());
    }
  });
}

// ------------------------------------------------------------ state changes

bool Engine::transition(JobRt& j, JobState to, const std::string& reason,
                        const std::function<void(db::Tx&)>& extra) {
  const JobState from = j.view.state;
  const double progress = to == JobState::done ? 1.0
                          : (to >= JobState::approaching && to <= JobState::returning)
                              ? stage_index(to) / 6.0
                              : j.view.progress;
  try {
    store_.write([&](db::Tx& tx) {
      tx.set_job_state(j.view.id, from, to, reason);
      if (progress != j.view.progress) tx.set_job_progress(j.view.id, progress);
      if (extra) extra(tx);
    });
  } catch (const std::exception& e) {
    spdlog::error("job {}: {} -> {} not written: {}", j.view.id, api::to_string(from),
                  api::to_string(to), e.what());
    return false;
  }
  cache_.invalidate(j.view.id);
  j.view.state = to;
  j.view.reason = reason;
  j.view.progress = j.saved_progress = progress;
  j.view.updated_ms = db::now_ms();
  if (to == JobState::lifting && j.view.kind == JobKind::park) wake_blocked();  // its car no longer waits in the bay
  spdlog::info("job {} {} -> {}{}{}", j.view.id, api::to_string(from), api::to_string(to),
               reason.empty() ? "" : ": ", reason);
  publish_job(j);
  return true;
}

namespace {
/// Where the DB has the car standing (car_between_robots at the lower), kept when it stays parked.
std::optional<api::Pose2> recorded_position(db::Tx& tx, const std::string& plate) {
  const auto v = tx.vehicle(plate);
  return v ? v->position : std::nullopt;
}
}  // namespace

void Engine::apply_done(db::Tx& tx, const JobRt& j) {
  if (j.view.kind == JobKind::park) {
    tx.set_slot(j.view.slot, api::SlotState::occupied, j.view.plate, j.view.id);
    tx.put_vehicle({j.view.plate, api::VehicleState::parked, j.view.slot, j.view.car, j.view.id, 0,
                    recorded_position(tx, j.view.plate)});
  } else {
    tx.set_slot(j.view.slot, api::SlotState::free, "", 0);
    tx.put_vehicle({j.view.plate, api::VehicleState::retrieved, "", j.view.car, j.view.id, 0});
  }
}

/// What a job that ends early leaves behind, by how far it got.
void Engine::apply_release(db::Tx& tx, const JobRt& j) {
  const JobState s = j.view.state;
  const bool park = j.view.kind == JobKind::park;
  if (s == JobState::returning) {  // the car was already put down
    apply_done(tx, j);
    return;
  }
  if (park && !j.view.slot.empty()) {
    auto slot = tx.slot(j.view.slot);
    if (slot && slot->state == api::SlotState::reserved && slot->job_id == j.view.id) {
      tx.set_slot(j.view.slot, api::SlotState::free, "", 0);
    }
  }
  if (api::car_is_carried(s)) {
    if (!park && s != JobState::lifting) tx.set_slot(j.view.slot, api::SlotState::free, "", 0);
    tx.put_vehicle({j.view.plate, api::VehicleState::stranded, "", j.view.car, j.view.id, 0});
  } else if (park) {
    tx.delete_vehicle(j.view.plate);  // still at the entry bay: not in the garage
  } else {  // a retrieve that ended before its lift: the car stands where it stood
    tx.put_vehicle({j.view.plate, api::VehicleState::parked, j.view.slot, j.view.car, j.view.id, 0,
                    recorded_position(tx, j.view.plate)});
  }
}

void Engine::end_job(JobRt& j, JobState to, const std::string& reason, const std::string& stop_cause) {
  const JobState was = j.view.state;
  const bool moving = robots_moving(was);
  const auto strand = api::car_is_carried(was) ? stranded_at(j, was) : std::nullopt;
  if (!transition(j, to, reason, [&](db::Tx& tx) {
        apply_release(tx, j);
        if (strand) tx.put_stranded(stranded_row(j.view.plate, *strand));
      }))
    return;
  if (j.step_timer) j.step_timer->cancel();
  if (j.plan) planner_release(j.view.id);
  if (was == JobState::returning) {  // the car was put down before the job ended
    planner_parked(j.view.slot, j.view.kind == JobKind::park ? std::optional(j.view.car) : std::nullopt);
  } else if (api::car_is_carried(was) && j.view.kind == JobKind::retrieve && was != JobState::lifting) {
    planner_parked(j.view.slot, std::nullopt);
  }
  for (const auto& rid : {j.view.leader, j.view.follower}) {
    if (rid.empty()) continue;
    bool stop = false;
    {
      std::lock_guard lk(rmu_);
      auto& r = robots_.at(rid);
      if (r.view.job_id != j.view.id) continue;
      stop = moving && r.link && !stop_cause.empty();
      if (stop) r.link->send(rp::Stop{j.view.id, stop_cause});
    }
    free_robot(rid, stop);
  }
  if (strand) keep_stranded(j.view.plate, *strand);
  active_.erase(j.view.id);
}

namespace {
/// The car between a docked pair: the midpoint of the two robots (docked on
/// either side at the same offset), heading the mean of theirs.
api::Pose2 car_between(const api::Pose2& a, const api::Pose2& b) {
  return api::Pose2{(a.x + b.x) / 2, (a.y + b.y) / 2, a.theta + 0.5 * std::remainder(b.theta - a.theta, 2 * M_PI)};
}
}  // namespace

std::optional<api::Pose2> Engine::car_between_robots(const JobRt& j) const {
  std::lock_guard lk(rmu_);
  const auto l = robots_.find(j.view.leader), f = robots_.find(j.view.follower);
  if (l == robots_.end() || f == robots_.end()) return std::nullopt;
  return car_between(l->second.view.pose, f->second.view.pose);
}

api::Pose2 Engine::retrieve_pickup(const std::string& plate, const std::string& slot, const api::Pose2& centre) const {
  std::optional<api::VehicleView> v;
  try {
    v = store_.vehicle(plate);
  } catch (const std::exception& e) {
    spdlog::warn("car {}: its recorded position not read ({}); docking on slot {}'s centre", plate, e.what(), slot);
    return centre;
  }
  if (!v || !v->position) return centre;
  const api::Pose2& p = *v->position;
  const double off = std::hypot(p.x - centre.x, p.y - centre.y);
  const double turn = std::abs(std::remainder(p.theta - centre.theta, 2 * M_PI));
  if (!(off <= kMaxSetDownOffset_m) || !(turn <= kMaxSetDownTurn_rad)) {
    spdlog::warn("car {}: recorded {:.3f} m and {:.2f} deg from the centre of slot {}; docking on the centre", plate,
                 off, turn * 180 / M_PI, slot);
    return centre;
  }
  return p;
}

std::optional<Engine::Stranded> Engine::stranded_at(const JobRt& j, JobState was) const {
  const bool park = j.view.kind == JobKind::park;
  if (!park && was == JobState::lifting) return std::nullopt;  // still in its slot: the planner has it there
  Stranded c;
  c.car = j.view.car;
  c.leader = j.view.leader;
  c.follower = j.view.follower;
  c.job_id = j.view.id;
  if (was == JobState::lifting) {
    c.pose = garage_.bay(j.view.bay)->pose;  // not moved yet: still on the entry bay
  } else {
    const auto at = car_between_robots(j);
    if (!at) return std::nullopt;
    c.pose = *at;
  }
  return c;
}

void Engine::keep_stranded(const std::string& plate, const Stranded& c) {
  spdlog::info("car {} stranded at ({:.2f}, {:.2f}); an obstacle for later plans until an operator clears it",
               plate, c.pose.x, c.pose.y);
  stranded_[plate] = c;
}

db::StrandedRow Engine::stranded_row(const std::string& plate, const Stranded& c) {
  return db::StrandedRow{plate, c.pose, c.car, c.leader, c.follower, c.job_id, 0};
}

void Engine::clear_stranded(std::string plate, std::optional<std::string> slot, Reply reply) {
  asio::post(strand_, [this, plate = std::move(plate), slot = std::move(slot), reply = std::move(reply)] {
    const auto v = store_.vehicle(plate);
    if (!v) return reply(404, error_body(404, "vehicle_not_found", "plate", "no car " + plate));
    if (v->state != api::VehicleState::stranded) {
      return reply(409, error_body(409, "not_stranded", "plate",
                                   "car " + plate + " is " + std::string(api::to_string(v->state)) + ", not stranded"));
    }
    if (slot) {
      const auto* geo = garage_.slot(*slot);
      if (!geo) return reply(422, error_body(422, "unknown_slot", "slot", "no slot '" + *slot + "'"));
      if (!garage_.fits(*geo, v->car)) {
        return reply(422, error_body(422, "car_too_large", "slot", "the car does not fit slot '" + *slot + "'"));
      }
    }
    int status = 200;
    std::string body;
    try {
      store_.write([&](db::Tx& tx) {
        if (slot) {
          const auto s = tx.slot(*slot);
          if (!s || s->state != api::SlotState::free || tx.active_job_for_slot(*slot) != 0) {
            status = 409;
            body = error_body(409, "slot_occupied", "slot", "slot '" + *slot + "' is not free");
            return;
          }
          tx.set_slot(*slot, api::SlotState::occupied, plate, v->job_id);
        }
        tx.delete_stranded(plate);
        auto nv = *v;
        nv.state = slot ? api::VehicleState::parked : api::VehicleState::retrieved;
        nv.slot = slot.value_or("");
        nv.position.reset();  // placed by hand: not measured
        tx.put_vehicle(nv);
      });
    } catch (const std::exception& e) {
      return reply(503, error_body(503, "store_unavailable", "", std::string("not recorded: ") + e.what()));
    }
    if (status != 200) return reply(status, body);
    stranded_.erase(plate);
    if (slot) planner_parked(*slot, v->car);
    spdlog::info("stranded car {} cleared by an operator: {}", plate, slot ? "now parked in " + *slot : "out of the garage");
    const auto after = store_.vehicle(plate);
    reply(200, after ? api::encode(*after) : std::string("{}"));
    schedule();
  });
}

void Engine::requeue(JobRt& j, const std::string& reason) {
  const bool moving = robots_moving(j.view.state);
  const std::string leader = j.view.leader, follower = j.view.follower;
  if (!transition(j, JobState::queued, reason, [&](db::Tx& tx) {
        tx.set_job_assignment(j.view.id, j.view.slot, "", "");
      })) {
    return;
  }
  j.view.leader.clear();
  j.view.follower.clear();
  if (j.step_timer) j.step_timer->cancel();
  if (j.plan) planner_release(j.view.id);
  j.plan.reset();
  j.waiting.clear();
  for (const auto& rid : {leader, follower}) {
    bool stop = false;
    {
      std::lock_guard lk(rmu_);
      auto& r = robots_.at(rid);
      if (r.view.job_id != j.view.id) continue;
      stop = moving && r.link;
      if (stop) r.link->send(rp::Stop{j.view.id, "partner_lost"});
    }
    free_robot(rid, stop);
  }
  (j.view.kind == JobKind::retrieve ? retrieve_q_ : park_q_).push_front(j.view.id);
}

void Engine::free_robot(const std::string& id, bool stopped) {
  std::lock_guard lk(rmu_);
  const auto it = robots_.find(id);
  if (it == robots_.end()) return;  // a job without its pair (queued)
  auto& r = it->second;
  r.view.job_id = 0;
  r.view.role.clear();
  if (r.link) r.view.status = stopped ? api::RobotStatus::stopped : api::RobotStatus::idle;
  publish_robot(r);
}

void Engine::cancel(std::int64_t id, Reply reply) {
  asio::post(strand_, [this, id, reply = std::move(reply)] {
    const auto it = active_.find(id);
    if (it == active_.end() || api::is_terminal(it->second.view.state)) return refuse_cancel(id, reply);
    end_job(it->second, JobState::cancelled, "cancelled by operator", "cancel");
    if (active_.count(id)) return cancel_not_recorded(id, reply);  // end_job forgets the jobs it ended
    const auto after = store_.job(id);
    if (!after) return cancel_not_recorded(id, reply);
    reply(200, api::encode(*after));
    schedule();
  });
}

void Engine::refuse_cancel(std::int64_t id, const Reply& reply) {
  const auto j = store_.job(id);
  if (!j) return reply(404, error_body(404, "job_not_found", "id", "no job " + std::to_string(id)));
  reply(409, error_body(409, "job_finished", "id",
                        "job " + std::to_string(id) + " is already " + std::string(api::to_string(j->state))));
}

void Engine::cancel_not_recorded(std::int64_t id, const Reply& reply) {
  const auto j = store_.job(id);
  if (j && api::is_terminal(j->state)) {
    // Its record has moved on from the state the engine holds: the job has
    // ended, and a cancel changes nothing.
    spdlog::warn("job {}: the engine holds it {}, its record says {}", id,
                 api::to_string(active_.count(id) ? active_.at(id).view.state : j->state), api::to_string(j->state));
    return refuse_cancel(id, reply);
  }
  reply(500, error_body(500, "store_error", "", "the cancel was not recorded"));
}

// ------------------------------------------------------------ robots

void Engine::robot_online(const std::string& id, const std::string& link_address,
                          std::shared_ptr<RobotLink> link) {
  asio::post(strand_, [this, id, link_address, link] {
    std::shared_ptr<RobotLink> old;
    {
      std::lock_guard lk(rmu_);
      auto& r = robots_[id];
      old = std::move(r.link);
      r.view.id = id;
      r.link = link;
      r.link_address = link_address;
      r.view.last_seen_ms = db::now_ms();
      // A robot starts as "stopped" until its first state report says idle;
      // it may be holding a car from before a restart.
      r.view.status = r.view.job_id ? api::RobotStatus::busy : api::RobotStatus::stopped;
      publish_robot(r);
    }
    if (old) old->close("replaced by a new session");  // its end is stale: robot_offline ignores it
    else ++metrics_.robots_connected;
  });
}

void Engine::robot_offline(const std::string& id, const std::string& reason, bool dead,
                           const RobotLink* link) {
  asio::post(strand_, [this, id, reason, dead, link] {
    std::int64_t job = 0;
    {
      std::lock_guard lk(rmu_);
      auto it = robots_.find(id);
      if (it == robots_.end() || !it->second.link || it->second.link.get() != link) return;
      it->second.link.reset();
      it->second.view.status = dead ? api::RobotStatus::dead : api::RobotStatus::offline;
      job = it->second.view.job_id;
      publish_robot(it->second);
    }
    --metrics_.robots_connected;
    if (dead) ++metrics_.robots_dead_total;
    spdlog::warn("robot {} {}: {}", id, dead ? "dead" : "offline", reason);
    auto jt = active_.find(job);
    if (job == 0 || jt == active_.end()) return;
    JobRt& j = jt->second;
    const std::string why = "robot " + id + " lost (" + reason + ")";
    if (j.view.state == JobState::planning || j.view.state == JobState::approaching) {
      // The car has not been touched: re-plan with another pair.
      requeue(j, why + "; re-planning");
    } else {
      end_job(j, JobState::failed, why, "partner_lost");
    }
    schedule();
  });
}

void Engine::robot_message(const std::string& id, rp::Message m, const RobotLink* link) {
  asio::post(strand_, [this, id, link, m = std::move(m)] {
    {
      std::lock_guard lk(rmu_);
      auto it = robots_.find(id);
      if (it == robots_.end()) return;
      if (it->second.link.get() != link) return refuse(id, RobotRefusal::stale_session, m);
      it->second.view.last_seen_ms = db::now_ms();
    }
    if (const auto why = job_message_refusal(id, m)) return refuse(id, *why, m);
    try {
      take_robot_message(id, m);
    } catch (const std::exception& e) {
      // A bug, not the robot's fault: say so, and keep serving.
      spdlog::error("robot {}: {} not handled: {}", id, rp::type_name(m), e.what());
    }
  });
}

namespace {

/// The job (and the step, if any) a robot's message is about; 0 if none.
struct About {
  std::int64_t job_id = 0;
  const std::string* step_id = nullptr;
  bool needs_waiting = false;  ///< only while the robot has not completed the step
};

About about(const rp::Message& m) {
  if (const auto* c = std::get_if<rp::StepCompleted>(&m)) return {c->job_id, &c->step_id, true};
  if (const auto* p = std::get_if<rp::StepProgress>(&m)) return {p->job_id, &p->step_id, true};
  if (const auto* f = std::get_if<rp::StepFailed>(&m)) return {f->job_id, &f->step_id, false};
  if (const auto* s = std::get_if<rp::Stopped>(&m)) return {s->job_id, nullptr, false};
  return {};
}

}  // namespace

std::optional<RobotRefusal> Engine::job_message_refusal(const std::string& robot, const rp::Message& m) const {
  const About a = about(m);
  const bool stopped = std::holds_alternative<rp::Stopped>(m);
  if (!a.step_id && !stopped) return std::nullopt;  // not about a job (state, heartbeat)
  const auto it = a.job_id == 0 ? active_.end() : active_.find(a.job_id);
  // A stop outside a job under way is the robot's own state.
  if (it == active_.end()) return stopped ? std::nullopt : std::optional(RobotRefusal::job_not_active);
  const JobRt& j = it->second;
  if (robot != j.view.leader && robot != j.view.follower) return RobotRefusal::not_assigned;
  if (!a.step_id) return std::nullopt;
  if (a.step_id->empty() || *a.step_id != j.step_id || !j.sent_to.count(robot)) return RobotRefusal::wrong_step;
  if (a.needs_waiting && !j.waiting.count(robot)) return RobotRefusal::wrong_step;
  return std::nullopt;
}

void Engine::refuse(const std::string& robot, RobotRefusal why, const rp::Message& m) {
  ++metrics_.robot_messages_refused[static_cast<std::size_t>(why)];
  const About a = about(m);
  const std::string step = a.step_id ? *a.step_id : std::string();
  // A step message that crossed the job's end is the usual race, not an attack.
  const auto level = why == RobotRefusal::job_not_active ? spdlog::level::info : spdlog::level::warn;
  spdlog::log(level, "robot {}: {} refused ({}): job {} step '{}'", robot, rp::type_name(m), to_string(why),
              a.job_id, step);
}

void Engine::take_robot_message(const std::string& id, const rp::Message& m) {
  if (auto* hb = std::get_if<rp::Heartbeat>(&m)) advance_robot_clock(hb->clock_s);
  if (auto* s = std::get_if<rp::StateReport>(&m)) {
    advance_robot_clock(s->clock_s);
    on_state(id, *s);
  } else if (auto* c = std::get_if<rp::StepCompleted>(&m)) {
    on_step_completed(id, *c);
  } else if (auto* p = std::get_if<rp::StepProgress>(&m)) {
    on_step_progress(id, *p);
  } else if (auto* f = std::get_if<rp::StepFailed>(&m)) {
    end_job(active_.at(f->job_id), JobState::failed,
            "robot " + id + " failed step " + f->step_id + ": " + f->reason, "partner_failed");
    schedule();
  } else if (auto* st = std::get_if<rp::Stopped>(&m)) {
    on_stopped(id, *st);
  }
}

void Engine::on_stopped(const std::string& robot, const rp::Stopped& m) {
  if (auto it = active_.find(m.job_id); m.job_id != 0 && it != active_.end()) {
    end_job(it->second, JobState::failed, "robot " + robot + " stopped: " + m.cause, "partner_stopped");
    schedule();
  }
  std::lock_guard lk(rmu_);
  auto& r = robots_.at(robot);
  if (r.view.job_id == 0) {
    r.view.status = api::RobotStatus::stopped;
    publish_robot(r);
  }
}

void Engine::on_state(const std::string& id, const rp::StateReport& s) {
  bool became_idle = false;
  bool save = false;
  std::vector<db::StrandedRow> moved_cars;
  {
    std::lock_guard lk(rmu_);
    auto& r = robots_.at(id);
    r.view.pose = s.pose;
    // Moving robots are events too (the dashboard's map): each report that
    // moved the robot by 1 cm or 0.5 deg since the last event.
    if (std::hypot(s.pose.x - r.published_pose.x, s.pose.y - r.published_pose.y) > 0.01 ||
        std::abs(std::remainder(s.pose.theta - r.published_pose.theta, 2 * M_PI)) > 0.0087) {
      publish_robot(r);
    }
    const auto now = db::now_ms();
    if (now - r.last_pose_saved_ms > 2000) {
      r.last_pose_saved_ms = now;
      save = true;
    }
    if (s.lifted) {  // a pair still holding a stranded car: it is where they are
      for (auto& [car_plate, c] : stranded_) {
        if (c.leader != id && c.follower != id) continue;
        const auto l = robots_.find(c.leader), f = robots_.find(c.follower);
        if (l == robots_.end() || f == robots_.end()) continue;
        c.pose = car_between(l->second.view.pose, f->second.view.pose);
        if (save) moved_cars.push_back(stranded_row(car_plate, c));
      }
    }
    if (r.view.job_id == 0) {
      const auto want = s.mode == rp::RobotMode::idle ? api::RobotStatus::idle : api::RobotStatus::stopped;
      if (want != r.view.status) {
        became_idle = want == api::RobotStatus::idle;
        r.view.status = want;
        publish_robot(r);
      }
      // Still busy with a job this server does not know (e.g. after a restart).
      if (s.mode == rp::RobotMode::busy && s.job_id != 0 && r.link) {
        r.link->send(rp::Stop{s.job_id, "unknown_job"});
      }
    }
  }
  if (save) {
    try {
      store_.note_robot_pose(id, s.pose);
      if (!moved_cars.empty()) {
        store_.write([&](db::Tx& tx) {
          for (const auto& c : moved_cars) tx.put_stranded(c);
        });
      }
    } catch (const std::exception& e) {
      spdlog::warn("robot {} pose not saved: {}", id, e.what());
    }
  }
  if (became_idle) schedule();
}

void Engine::on_step_progress(const std::string& robot, const rp::StepProgress& m) {
  JobRt& j = active_.at(m.job_id);  // job_message_refusal found it, with this step
  j.fraction[robot] = m.fraction;
  double f = 0;
  for (const auto& [r, v] : j.fraction) f += v;
  f /= 2.0;
  const double p = (stage_index(j.view.state) + std::clamp(f, 0.0, 1.0)) / 6.0;
  j.view.progress = p;
  if (p - j.saved_progress >= 0.02) {
    try {
      store_.write([&](db::Tx& tx) { tx.set_job_progress(j.view.id, p); });
      cache_.invalidate(j.view.id);
      j.saved_progress = p;
      publish_job(j);
    } catch (const std::exception& e) {
      spdlog::warn("job {} progress not saved: {}", j.view.id, e.what());
    }
  }
}

void Engine::on_step_completed(const std::string& robot, const rp::StepCompleted& m) {
  advance_robot_clock(m.clock_s);
  const auto it = active_.find(m.job_id);  // job_message_refusal found it, with this step
  JobRt& j = it->second;
  j.waiting.erase(robot);
  j.fraction[robot] = 1.0;
  if (!j.waiting.empty()) return;
  const JobState next = api::next_normal_state(j.view.state);
  if (next == JobState::done) {
    if (!transition(j, JobState::done, "", [&](db::Tx& tx) { apply_done(tx, j); })) return;
    planner_release(j.view.id);
    planner_parked(j.view.slot, j.view.kind == JobKind::park ? std::optional(j.view.car) : std::nullopt);
    free_robot(j.view.leader, false);
    free_robot(j.view.follower, false);
    active_.erase(it);
    schedule();
    return;
  }
  std::function<void(db::Tx&)> record_set_down;
  if (next == JobState::returning && j.view.kind == JobKind::park) {
    // The car is down: record where its pair measured it, for its retrieve.
    record_set_down = [&j, at = car_between_robots(j)](db::Tx& tx) {
      if (auto v = tx.vehicle(j.view.plate); v && at) {
        v->position = at;
        tx.put_vehicle(*v);
      }
    };
  }
  if (transition(j, next, "", record_set_down)) dispatch_step(j);
}

void Engine::publish_job(const JobRt& j) {
  if (hub_.subscribers() == 0) return;  // nothing to encode for
  api::ChangeEvent e;
  e.type = "job";
  e.job = j.view;
  hub_.publish("job", api::encode(e));
}
void Engine::publish_robot(const RobotRt& r) {
  r.published_pose = r.view.pose;
  if (hub_.subscribers() == 0) return;
  api::ChangeEvent e;
  e.type = "robot";
  e.robot = r.view;
  hub_.publish("robot", api::encode(e));
}

void Engine::plan(std::int64_t job_id, Reply reply) {
  asio::post(strand_, [this, job_id, reply = std::move(reply)] {
    auto it = active_.find(job_id);
    if (it == active_.end() || !it->second.plan) {
      return reply(404, api::encode(api::ApiError{404, "no_plan", "id",
                                                  "job " + std::to_string(job_id) +
                                                      " has no plan now (queued, planning, or ended)"}));
    }
    reply(200, plan_json(it->second.view, *it->second.plan));
  });
}

std::vector<api::RobotView> Engine::robots() const {
  std::lock_guard lk(rmu_);
  std::vector<api::RobotView> out;
  for (const auto& [id, r] : robots_) out.push_back(r.view);
  return out;
}

// ------------------------------------------------------------ restart

void Engine::recover() {
  // Last reported poses, so re-planning starts from where the robots were.
  for (const auto& row : store_.robots()) {
    auto it = robots_.find(row.id);
    if (it != robots_.end() && row.last_seen_ms > 0) it->second.view.pose = row.last_pose;
  }
  // The cars stranded before the restart stay obstacles until cleared.
  for (const auto& c : store_.stranded_cars()) {
    if (!c.pose) {
      spdlog::warn("car {} is stranded at an unknown place (stranded before schema 5): no obstacle for plans; "
                   "POST /api/v1/vehicles/{}/clear once it has been moved", c.plate, c.plate);
      continue;
    }
    stranded_[c.plate] = Stranded{c.car, *c.pose, c.leader, c.follower, c.job_id};
  }
  if (!stranded_.empty()) spdlog::info("recovery: {} stranded car(s) kept as obstacles", stranded_.size());
  std::size_t requeued = 0, failed = 0, finished = 0, kept = 0;
  for (const auto& v : store_.unfinished_jobs()) {
    JobRt j;
    j.view = v;
    j.saved_progress = v.progress;
    switch (v.state) {
      case JobState::queued:
        ++kept;
        break;
      case JobState::planning:
      case JobState::approaching:
        // Nothing touched the car: plan again from where the robots report.
        if (!transition(j, JobState::queued, "server restarted before the car was reached; re-planning",
                        [&](db::Tx& tx) { tx.set_job_assignment(v.id, v.slot, "", ""); })) {
          continue;
        }
        j.view.leader.clear();
        j.view.follower.clear();
        ++requeued;
        break;
      case JobState::returning:
        // The car was already put down in place; only the robots' return was left.
        if (transition(j, JobState::done, "server restarted during the robots' return; car in place",
                       [&](db::Tx& tx) { apply_done(tx, j); })) {
          ++finished;
        }
        continue;
      default:
        // docking .. lowering: the robots were at or under the car. Their
        // controllers stop on a lost server; an operator must check the car.
        const auto strand = api::car_is_carried(v.state) ? stranded_at(j, v.state) : std::nullopt;
        if (transition(j, JobState::failed,
                       "server restarted while the car was being " +
                           std::string(api::to_string(v.state)) + "; check the car before reuse",
                       [&](db::Tx& tx) {
                         apply_release(tx, j);
                         if (strand) tx.put_stranded(stranded_row(v.plate, *strand));
                       })) {
          ++failed;
          if (strand) keep_stranded(v.plate, *strand);
        }
        continue;
    }
    (j.view.kind == JobKind::retrieve ? retrieve_q_ : park_q_).push_back(j.view.id);
    active_.emplace(j.view.id, std::move(j));
  }
  if (requeued + failed + finished + kept > 0) {
    spdlog::info("recovery: {} queued, {} re-queued for planning, {} completed, {} failed", kept,
                 requeued, finished, failed);
  }
}

}  // namespace icart::server
