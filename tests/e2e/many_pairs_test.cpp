// Three pairs at once in the large garage, 30 parks through both entry
// bays: the simulator's independent monitor records no contact at all, and
// every car stands where the server's DB says, within 5 cm and 2 degrees of
// its slot's centre and heading.
#include "e2e.hpp"

#include <filesystem>

using namespace icart;
using namespace icart::e2e;

// History (docs/e2e.md has the details). It was disabled from its first run
// (2026-12-13) until 2026-12-17: contacts between pairs, late jobs re-timed
// into each other, and transports going unstable at their start. Enabled on
// 2026-12-17 after two runs on tree cf4f189 + the lift's give-way
// (robot_agent: a lift ends once the robot has unloaded its coupling):
// (f) without the give-way, 30 of 30 done and every car where the DB says,
// but 3 robot-car contacts 1.6-2.7 s into job 25's transport (it started
// with 139 N / -130 N on the two couplings, the follower ringing at 2.5 Hz);
// (g) with it, passed: 30 of 30, no contact, 1664 s simulated, 141 s of wall
// time; the largest force on a robot at a transport's start 148 -> 45 N
// (mean 56 -> 10 N).
// 2026-12-17, session 7 (runs of 3-9 min at load 6-16, another test or
// benchmark running): on the tree of session 6's end 2 of 4 passed, the two
// failures the same: job 24's transport (sideways out of IN1) went unstable
// 1.5-2 s in, a robot touching car E2E-B25: the give-way had turned the
// casters (a turn-back tried for it was reverted, see below). Then 3 of 3 failed with one
// robot-robot contact, R1 / R3 at t = 483-485 s: job 10's transport was held
// 50 s (for a conflict already past) with its robots docked in the entry
// bay unreserved, and job 12's approach was planned through them (the
// adapter now trims history and reserves a held job where it stands). On
// that tree (cf6717c): 2 of 3 passed, recorded positions within 1.2 cm and
// 0.35 deg of the truth; the third had one robot-car contact 1.7 s into job
// 20's transport (out of IN2 along the car: the leader's moment reached
// 60 N m and the follower's heading estimate swung 2.4 deg), the yaw margin
// at a transport's start that README "Known problems" describes. In the
// fresh-clone CI run on that tree all three tries failed: the first with 2
// robot-robot contacts (R1 / R3, R2 / R3 at t = 467-470 s: job 10's R3 held
// at its pre-dock pose in the way of job 9's return, already committed: the
// cascade case), the two retries on job 20's start again. Without the
// caster turn-back (reverted), 2 of 2 passed (306 s under load, 131 s alone).
//
// Earlier: run on 2026-12-13 (server
// and planner at f53eca3, agent at ea140d7) the simulator's monitor recorded
// 13 contacts in the first 400 simulated seconds (robot-robot between pairs,
// e.g. R1/R3 at t = 49 s, R3/R6 at 82 s; robot-car while docking, e.g.
// R3/E2E-B3 at 51 s), job 8 failed planning ("blocked by reserved motion
// 'R2 return' of job 6") and job 10 failed (robot R2 lost). It also needs
// 8-10 minutes of wall time on this 2-core machine (lockstep ran at 2-3x
// real time with six agents under the other engineers' load).
// Since then (fee6d9c, c29db14, f250760, 9f31f1c): a park's car waiting in
// its bay is an obstacle for other plans, a late job's re-timing keeps 2 s of
// slack, a retrieve waits for its exit bay, and the simulator answers its
// control channel while it waits for a slow agent. Rerun 2026-12-13 03:22
// (killed after 9 jobs done): job 5's re-timing still failed ("did not
// re-time", its robots docked in a bay another job's return was planned to
// cross right after their planned departure: find_wait plans new motions
// flush against others, no slack), job 8 failed planning ("the transport:
// blocked by reserved motion 'R2 return' of job 6") and left its car in
// its bay, so the test could not go on; job 11 failed "tracking error limit".
// Runs of 2026-12-13 07:17-08:46 (session 4), each 8-10 min of wall time at
// load 8-18: (a) tree 657d26d: job 17's transport went unstable at its
// start, both robots turning against the car in opposite senses (the yaw
// fix below), 5 contacts, its car left in IN1 so the test could not go on;
// (b) same tree: passed, 30 of 30, no contact, 1691 s simulated; (c) with
// the yaw stiffness and caster fixes (724d642, b939f5c): 21 done and no
// contact when a load spike (load average 32) left the server silent for
// 81 s and the agents lost it; (d) same: all 30 parks done, every car within
// 5 cm / 2 deg, no robot-car contact, but 2 robot-robot contacts (R3 / R5 at
// t = 1144 s, R4 / R5 at 1146 s). Read again on 2026-12-13 (session 5) from
// its server log: job 20's return (R3 / R4) went out 73 s late, unreserved
// ("the planner did not re-time"), and met job 22's transport (R5 / R6)
// leaving IN1; the re-timing had failed because it put R3 / R4 back in IN1,
// where they had stood docked before their transport.
// Session 5 (tree c650940 + the held step and the two re-timing fixes, see
// docs/server.md "A late job"): (e) 25 jobs done in about 4 min of wall
// time; one dock held 8 tries (4 s), after which R1 / R3 came within 6.5 cm
// (a held job's standing is not reserved: another job's committed return
// passed by); then job 25's transport went unstable 0.8 s after its start
// (the leader's fx oscillating +-150-170 N at about 2.2 Hz, the car yawing
// 1.571 -> 1.475 rad, "R6 stopped: partner stopped"), its car was left in
// IN1 and 3 robot-car contacts followed.
TEST(E2E, ThreePairsThirtyJobsNoCollisionEveryCarWhereTheDbSays) {
  constexpr int kJobs = 30;
  launch::Garage g(options("garages/large.json", {"P1", "P2", "P3"}));
  std::cout << "run directory (kept with ICART_E2E_KEEP=1): "
            << std::filesystem::path(g.db_path()).parent_path().string() << "\n";
  const auto L = layout::load_layout(g.garage_file());
  const auto api = g.rest();
  const std::vector<std::string> bays = {"IN1", "IN2"};
  struct Car {
    std::string plate, bay;
    std::int64_t id = 0;
    std::string state;
  };
  std::vector<Car> cars(kJobs);
  for (int i = 0; i < kJobs; ++i) {
    cars[static_cast<std::size_t>(i)].plate = "E2E-B" + std::to_string(i + 1);
    cars[static_cast<std::size_t>(i)].bay = bays[static_cast<std::size_t>(i) % bays.size()];
  }
  // A car drives into its bay once the previous car there has been carried
  // at least a car length away (the simulator's poses).
  auto bay_clear = [&](const launch::SimStatus& s, const std::string& bay) {
    const auto* b = L.find_bay(bay);
    for (const auto& c : s.cars)
      if (std::hypot(c.x - b->pose.x, c.y - b->pose.y) < 6.0) return false;
    return true;
  };
  std::set<std::string> leaders;
  const auto deadline = std::chrono::steady_clock::now() + 1500s;  // hang guard
  std::size_t next = 0;
  int over = 0;
  while (over < kJobs && std::chrono::steady_clock::now() < deadline) {
    const auto s = g.sim_status();
    for (std::size_t k = next; k < cars.size() && k < next + 2; ++k) {
      Car& c = cars[k];
      if (c.id != 0 || !bay_clear(s, c.bay)) continue;
      const auto& m = kCarMix[k % kCarMix.size()];
      c.id = arrive_and_park(g, c.plate, c.bay, m.length, m.width, m.mass_kg);
      ASSERT_GT(c.id, 0);
    }
    while (next < cars.size() && cars[next].id != 0) ++next;
    over = 0;
    for (Car& c : cars) {
      if (c.id == 0) continue;
      if (c.state != "done" && c.state != "failed" && c.state != "cancelled") {
        const auto j = api.job(c.id);
        if (j) {
          c.state = j->state;
          if (!j->leader.empty()) leaders.insert(j->leader + "+" + j->follower);
        }
      }
      if (c.state == "done" || c.state == "failed" || c.state == "cancelled") ++over;
    }
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_EQ(over, kJobs) << "jobs did not all end in time";
  int done = 0;
  for (const Car& c : cars) {
    EXPECT_EQ(c.state, "done") << c.plate << ": " << api.job(c.id)->reason;
    done += c.state == "done";
  }
  EXPECT_EQ(done, kJobs);
  std::set<std::string> pairs_used;
  for (const auto& l : leaders) pairs_used.insert(l);
  std::cout << "pairs (leader+follower) that worked: ";
  for (const auto& p : pairs_used) std::cout << p << " ";
  std::cout << "\n";
  EXPECT_GE(pairs_used.size(), 3u) << "all three pairs must have carried cars";

  // Every car where the DB says, checked against the simulator's truth.
  const auto s = g.sim_status();
  Db db(g.db_path());
  const auto vehicles = db.query("select plate, state, slot, x, y, theta from vehicles");
  EXPECT_EQ(vehicles.size(), static_cast<std::size_t>(kJobs));
  std::set<std::string> slots;
  double worst_cm = 0, worst_deg = 0;  // the recorded set-down pose against the truth
  std::vector<double> placement_mm;    // each car's centre against its slot's (the truth)
  double placement_worst_deg = 0;
  for (const auto& v : vehicles) {
    EXPECT_EQ(col(v, "state"), "parked") << col(v, "plate");
    const auto* sl = L.find_slot(col(v, "slot"));
    ASSERT_NE(sl, nullptr) << col(v, "plate") << " in '" << col(v, "slot") << "'";
    slots.insert(sl->id);
    EXPECT_TRUE(car_at(s, col(v, "plate"), sl->pose, "slot " + sl->id));
    // The position the server recorded at the lower (its retrieve docks there).
    ASSERT_FALSE(col(v, "x").empty()) << col(v, "plate") << ": no recorded position";
    const layout::Pose2 at{std::stod(col(v, "x")), std::stod(col(v, "y")), std::stod(col(v, "theta"))};
    EXPECT_TRUE(car_at(s, col(v, "plate"), at, "its recorded position", 0.02, 1.0));
    if (const auto* c = s.car(col(v, "plate"))) {
      placement_mm.push_back(1e3 * std::hypot(c->x - sl->pose.x, c->y - sl->pose.y));
      placement_worst_deg = std::max(placement_worst_deg, std::abs(angle_diff(c->theta, sl->pose.theta)) * 180 / M_PI);
      worst_cm = std::max(worst_cm, 100 * std::hypot(c->x - at.x, c->y - at.y));
      worst_deg = std::max(worst_deg, std::abs(angle_diff(c->theta, at.theta)) * 180 / M_PI);
    }
    const auto row = db.one("select state, plate from slots where id=" + q(sl->id));
    EXPECT_EQ(col(row, "state"), "occupied");
    EXPECT_EQ(col(row, "plate"), col(v, "plate"));
  }
  EXPECT_EQ(slots.size(), static_cast<std::size_t>(kJobs)) << "one car per slot";
  EXPECT_EQ(col(db.one("select count(*) as n from slots where state!='free'"), "n"), std::to_string(kJobs));
  std::cout << "simulated " << s.t << " s for " << kJobs << " parks; recorded positions at most " << worst_cm
            << " cm and " << worst_deg << " deg from the truth\n";
  std::sort(placement_mm.begin(), placement_mm.end());
  if (!placement_mm.empty())
    std::cout << "placement against the slots' centres: median " << placement_mm[placement_mm.size() / 2]
              << " mm, max " << placement_mm.back() << " mm, heading max " << placement_worst_deg << " deg\n";
  const auto rep = g.stop();
  ASSERT_TRUE(g.final_report().has_value());
  EXPECT_EQ(rep.contacts.size(), 0u) << contacts_text(rep);
  std::cout << "closest a robot came to the car it carried: " << 100 * rep.min_carried_clearance_m << " cm ("
            << rep.min_carried_clearance_robot << " / " << rep.min_carried_clearance_car << " at t = "
            << rep.min_carried_clearance_t << " s; the dock gap is " << 100 * L.robot.dock_gap << " cm)\n";
}
