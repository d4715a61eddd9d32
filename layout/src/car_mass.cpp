#include "icart/layout/car_mass.hpp"

#include <algorithm>
#include <array>
#include <cstddef>

namespace icart::layout {
namespace {

struct ClassPoint {
  double area_m2, mass_kg;
};

// The middle of each class of car: footprint area and kerb mass.
constexpr std::array<ClassPoint, 4> kClasses{{
    {3.4 * 1.48, 850.0},     // kei car
    {4.2 * 1.75, 1225.0},    // compact
    {4.75 * 1.825, 1550.0},  // sedan
    {5.05 * 1.95, 2200.0},   // large SUV
}};

double along(const ClassPoint& a, const ClassPoint& b, double area) noexcept {
  return a.mass_kg + (area - a.area_m2) * (b.mass_kg - a.mass_kg) / (b.area_m2 - a.area_m2);
}

}  // namespace

double nominal_car_mass_kg(double length_m, double width_m) noexcept {
  if (!(length_m > 0) || !(width_m > 0)) return kMinCarMassKg;
  const double area = length_m * width_m;
  std::size_t i = 1;  // the segment [i - 1, i] that holds area (or the end one)
  while (i + 1 < kClasses.size() && area > kClasses[i].area_m2) ++i;
  return std::clamp(along(kClasses[i - 1], kClasses[i], area), kMinCarMassKg, kMaxCarMassKg);
}

double car_yaw_inertia(double mass_kg, double length_m, double width_m) noexcept {
  return kCarYawInertiaFactor * mass_kg * (length_m * length_m + width_m * width_m) / 12.0;
}

double carried_yaw_inertia(double car_mass_kg, double length_m, double width_m, double lifter_mass_kg,
                           double lifter_offset_m) noexcept {
  return car_yaw_inertia(car_mass_kg, length_m, width_m) + 2.0 * lifter_mass_kg * lifter_offset_m * lifter_offset_m;
}

}  // namespace icart::layout
