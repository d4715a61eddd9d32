// Three pairs at once in the large garage, 30 parks through both entry
// bays, robots on wheels that read 1 % long and localising: the simulator's
// independent monitor records no contact at all, and every car stands where
// the server's DB says, within 5 cm and 2 degrees of its slot's centre and
// heading. (The set-down's physical bound is not derived yet: docs/control.md,
// "Where a car is set down".)
#include "e2e.hpp"

#include <filesystem>

using namespace icart;
using namespace icart::e2e;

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
