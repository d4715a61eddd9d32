// The mass assumed for a car whose mass is not declared, the car's yaw
// inertia, and max_car.mass_kg in garage files.
#include "icart/layout/car_mass.hpp"
#include "icart/layout/layout.hpp"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <sstream>
#include <string>

using namespace icart::layout;

namespace {
std::string garage_text() {
  const char* s = std::getenv("ICART_SOURCE_DIR");
  std::ifstream in(std::string(s ? s : ".") + "/garages/demo.json");
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}
std::string with_replaced(std::string text, const std::string& from, const std::string& to) {
  const auto at = text.find(from);
  EXPECT_NE(at, std::string::npos) << from;
  if (at != std::string::npos) text.replace(at, from.size(), to);
  return text;
}
constexpr const char* kMaxCar = R"("max_car": {"length": 5.0, "width": 1.9, "wheelbase": 3.0, "track": 1.6, "mass_kg": 2500})";
}  // namespace

// The rule goes through the middle of each class of car (docs/garage-format.md).
TEST(CarMass, NominalMassIsEachClassesMiddleAtItsFootprint) {
  EXPECT_NEAR(nominal_car_mass_kg(3.4, 1.48), 850.0, 1e-9);
  EXPECT_NEAR(nominal_car_mass_kg(4.2, 1.75), 1225.0, 1e-9);
  EXPECT_NEAR(nominal_car_mass_kg(4.75, 1.825), 1550.0, 1e-9);
  EXPECT_NEAR(nominal_car_mass_kg(5.05, 1.95), 2200.0, 1e-9);
}

TEST(CarMass, NominalMassGrowsWithTheFootprintAndStaysInTheGaragesRange) {
  double last = 0;
  for (double l = 2.0; l <= 7.0; l += 0.1) {
    const double m = nominal_car_mass_kg(l, l * 0.4);
    EXPECT_GE(m, last);
    EXPECT_GE(m, kMinCarMassKg);
    EXPECT_LE(m, kMaxCarMassKg);
    last = m;
  }
  EXPECT_EQ(nominal_car_mass_kg(2.0, 1.0), kMinCarMassKg);
  EXPECT_EQ(nominal_car_mass_kg(7.0, 3.0), kMaxCarMassKg);
  EXPECT_EQ(nominal_car_mass_kg(0.0, 1.8), kMinCarMassKg);
}

// A uniform box, m (L^2 + W^2) / 12, plus 15 %; the lifters as point masses.
TEST(CarMass, YawInertiaIsTheBoxsPlusFifteenPercentAndTheLifters) {
  EXPECT_NEAR(car_yaw_inertia(1200.0, 4.0, 2.0), 1.15 * 1200.0 * 20.0 / 12.0, 1e-9);
  EXPECT_NEAR(carried_yaw_inertia(1200.0, 4.0, 2.0, 30.0, 1.5), 2300.0 + 2 * 30.0 * 2.25, 1e-9);
}

TEST(CarMass, MaxCarMassIsReadAndDefaultsToTheHeaviestClass) {
  EXPECT_EQ(parse_layout(garage_text(), "demo").max_car.mass_kg, 2500.0);
  const std::string without = with_replaced(garage_text(), kMaxCar,
                                       R"("max_car": {"length": 5.0, "width": 1.9, "wheelbase": 3.0, "track": 1.6})");
  EXPECT_EQ(parse_layout(without, "old").max_car.mass_kg, kDefaultMaxCarMassKg);
  const std::string light = with_replaced(garage_text(), kMaxCar,
                                     R"("max_car": {"length": 5.0, "width": 1.9, "wheelbase": 3.0, "track": 1.6, "mass_kg": 1600})");
  EXPECT_EQ(parse_layout(light, "light").max_car.mass_kg, 1600.0);
}

TEST(CarMass, AMaxCarMassOutsideTheRangeIsRefusedNamingTheField) {
  for (const char* bad : {"0", "499", "3001", "\"heavy\""}) {
    SCOPED_TRACE(bad);
    const std::string text = with_replaced(garage_text(), kMaxCar,
                                      std::string(R"("max_car": {"length": 5.0, "width": 1.9, "wheelbase": 3.0, "track": 1.6, "mass_kg": )") +
                                          bad + "}");
    try {
      (void)parse_layout(text, "bad");
      ADD_FAILURE() << "accepted";
    } catch (const LayoutError& e) {
      ASSERT_FALSE(e.issues().empty());
      EXPECT_EQ(e.issues()[0].field, "max_car.mass_kg");
    }
  }
}
