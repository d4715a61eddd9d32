#pragma once
// Car masses: the range the garage takes, and the mass assumed for a car whose
// mass is not declared (docs/garage-format.md, "Car masses").
namespace icart::layout {

/// The lightest and heaviest car any garage takes [kg] (kei cars are about
/// 700 kg, the largest SUVs about 2,500 kg; both with some room).
inline constexpr double kMinCarMassKg = 500.0;
inline constexpr double kMaxCarMassKg = 3000.0;
/// A layout's max_car.mass_kg when its file gives none: the heaviest class
/// of car in common use (large SUVs, up to 2,500 kg), as commercial
/// wheel-lifting parking robots are rated.
inline constexpr double kDefaultMaxCarMassKg = 2500.0;

/// The mass assumed for a car of this footprint whose mass was not declared:
/// piecewise linear in the footprint's area through the middle of each class
/// of car (kei 3.4 x 1.48 m, 850 kg; compact 4.2 x 1.75 m, 1,225 kg; sedan
/// 4.75 x 1.825 m, 1,550 kg; large SUV 5.05 x 1.95 m, 2,200 kg), extended
/// past the ends with the end segments' slopes and kept within
/// [kMinCarMassKg, kMaxCarMassKg]. Non-positive sizes give kMinCarMassKg.
double nominal_car_mass_kg(double length_m, double width_m) noexcept;

/// Yaw inertia of a car about its centre [kg m^2]: a uniform box,
/// m (L^2 + W^2) / 12, times kCarYawInertiaFactor (engine and wheels sit
/// at the ends: real cars are 10-20 % above the box).
inline constexpr double kCarYawInertiaFactor = 1.15;
double car_yaw_inertia(double mass_kg, double length_m, double width_m) noexcept;
/// Yaw inertia of a carried car about its centre [kg m^2]: the car's
/// (car_yaw_inertia) and two lifters of `lifter_mass_kg` each, as points
/// `lifter_offset_m` from the centre (the robots' docked offset).
double carried_yaw_inertia(double car_mass_kg, double length_m, double width_m, double lifter_mass_kg,
                           double lifter_offset_m) noexcept;

}  // namespace icart::layout
