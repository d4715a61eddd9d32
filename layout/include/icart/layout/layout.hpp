#pragma once
// The garage layout: what one garage file describes (docs/garage-format.md).
#include <array>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "icart/layout/car_mass.hpp"
#include "icart/layout/geometry.hpp"

namespace icart::layout {

/// The robot's footprint, docking geometry and motion limits.
struct RobotSpec {
  double length = 2.3;          ///< along the robot's long axis (m)
  double width = 1.0;           ///< across it (m)
  double dock_gap = 0.05;       ///< docked: lateral gap between robot body and car body (m)
  double insertion = 0.3;       ///< docking: straight sideways travel from the pre-dock pose (m)
  double max_speed = 1.0;       ///< driving alone (m/s)
  double max_accel = 0.5;       ///< (m/s^2)
  double max_yaw_rate = 0.6;    ///< (rad/s)
  double max_yaw_accel = 0.4;   ///< (rad/s^2)
};

/// Motion limits of the carried assembly (car plus two docked robots).
struct TransportLimits {
  double max_speed = 0.6;       ///< (m/s)
  double max_accel = 0.25;      ///< (m/s^2)
  double max_yaw_rate = 0.3;    ///< (rad/s)
  double max_yaw_accel = 0.2;   ///< (rad/s^2)
};

/// Car dimensions: the body is a length x width rectangle centred on the car pose.
struct CarSpec {
  double length = 0.0;     ///< (m)
  double width = 0.0;      ///< (m)
  double wheelbase = 0.0;  ///< (m)
  double track = 0.0;      ///< (m)
  double mass_kg = 0.0;    ///< (kg); 0: not known (see nominal_car_mass_kg)
};

/// A parking slot; `pose.theta` points towards the aisle the slot is reached from.
struct Slot {
  std::string id;
  Pose2 pose;
  double length = 0.0;
  double width = 0.0;
};

/// Where cars are handed over: entry bays receive cars to park, exit bays deliver retrieved cars.
struct Bay {
  enum class Kind { Entry, Exit, Both };
  std::string id;
  Kind kind = Kind::Both;
  Pose2 pose;  ///< where a car stands in the bay
  double length = 0.0;
  double width = 0.0;
};

/// A robot's parking spot when idle.
struct Home {
  std::string id;
  Pose2 pose;
};

/// One robot and where it lives.
struct RobotEntry {
  std::string id;
  std::string home;  ///< a Home id
};

/// Two robots that carry cars together (leader and follower are chosen per job).
struct RobotPair {
  std::string id;
  std::string robots[2];
};

/// A whole garage. Obstacles are oriented boxes; the outline is the inside of the outer walls.
struct Layout {
  std::string name;
  std::string source;  ///< file it was loaded from (for messages)
  Vec2 outline_min, outline_max;
  double wall_thickness = 0.3;
  std::vector<Box> walls;    ///< interior walls
  std::vector<Box> pillars;
  std::vector<Box> no_go;
  std::vector<Slot> slots;
  std::vector<Bay> bays;
  std::vector<Home> homes;
  std::vector<RobotEntry> robots;
  std::vector<RobotPair> pairs;
  RobotSpec robot;
  TransportLimits transport;
  CarSpec max_car;

  /// The slot with this id, or nullptr.
  const Slot* find_slot(std::string_view id) const;
  /// The bay with this id, or nullptr.
  const Bay* find_bay(std::string_view id) const;
  /// The home with this id, or nullptr.
  const Home* find_home(std::string_view id) const;
  /// The home pose of robot `robot_id`; throws std::out_of_range for an unknown robot.
  Pose2 home_of(std::string_view robot_id) const;
  /// Static obstacles: interior walls, pillars, no-go zones and the four outer walls.
  std::vector<Box> static_obstacles() const;
};

/// One problem found in a garage file.
struct LayoutIssue {
  std::string field;  ///< JSON path, e.g. "slots[3].pose.x"
  int line = 0;       ///< 1-based line in the file, 0 when unknown
  std::string message;
};

/// A garage file that was refused. what() is "file:line: field: message" for each issue.
class LayoutError : public std::runtime_error {
 public:
  LayoutError(std::string file, std::vector<LayoutIssue> issues);
  const std::string& file() const { return file_; }
  const std::vector<LayoutIssue>& issues() const { return issues_; }

 private:
  std::string file_;
  std::vector<LayoutIssue> issues_;
};

/// Reads, parses and validates a garage file; throws LayoutError (or for an unreadable file
/// LayoutError with field "" and the OS message).
Layout load_layout(const std::string& path);

/// Parses and validates garage JSON text; `source` names it in messages. Throws LayoutError.
Layout parse_layout(std::string_view json_text, std::string_view source);

/// Semantic checks on a parsed layout (geometry, robot gaps, aisle room, references);
/// returns every issue found, empty when the layout is usable. Lines are 0 here.
std::vector<LayoutIssue> validate_layout(const Layout& layout);

/// A car of this size and mass as the garage models it: its wheelbase and
/// track scale from max_car's by its length and width.
CarSpec car_of_size(const CarSpec& max_car, double length, double width, double mass_kg);

/// Footprint helpers derived from a layout, used by planner, server and simulator alike.
/// Robot footprint at `pose`.
Box robot_box(const RobotSpec& robot, const Pose2& pose);
/// Car body at `pose`.
Box car_box(const CarSpec& car, const Pose2& pose);
/// Lateral offset (m) of a docked robot's centre from the car centre: car_w/2 + dock_gap + robot_w/2.
double dock_offset(const RobotSpec& robot, const CarSpec& car);
/// Bounding box of the carried assembly (car and both docked robots) at the car pose.
Box assembly_box(const RobotSpec& robot, const CarSpec& car, const Pose2& car_pose);
/// The carried assembly exactly: {car body, left robot, right robot} at the car pose.
std::array<Box, 3> assembly_parts(const RobotSpec& robot, const CarSpec& car, const Pose2& car_pose);
/// Pose of the robot docked on `side` (+1 left of the car's heading, -1 right); same heading as the car.
Pose2 docked_pose(const RobotSpec& robot, const CarSpec& car, const Pose2& car_pose, int side);
/// Radius of the smallest circle about the car centre that holds the carried assembly.
double assembly_radius(const RobotSpec& robot, const CarSpec& car);

}  // namespace icart::layout
