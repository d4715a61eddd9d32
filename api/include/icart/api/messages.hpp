#pragma once
// One definition of every REST / TCP job-API message: the types, their JSON
// encoding, and their validation. The server, the robot agent, icartctl and
// the demo all use these functions; nothing else parses job JSON.
//
// JSON goes in and out as text so that no JSON library type appears in this
// header. Decoders never throw on bad input: they return a Parsed<T> whose
// error names the offending field.
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

namespace icart::api {

/// API version carried in every REST path (/api/v1/...).
inline constexpr int kApiVersion = 1;

/// A validation or request error, as sent in every 4xx/5xx JSON body:
/// {"error": {"code": "...", "field": "...", "message": "..."}}.
struct ApiError {
  int status = 400;        ///< HTTP status to answer with.
  std::string code;        ///< machine-readable: unknown_field, wrong_type, ...
  std::string field;       ///< JSON path of the offending field ("" if none).
  std::string message;     ///< human-readable explanation.
};

/// True if `s` is well-formed UTF-8, as every text of the API must be (JSON
/// is UTF-8): no stray continuation byte, overlong form, surrogate or code
/// point beyond U+10FFFF.
bool valid_utf8(std::string_view s);

/// Result of decoding: a value or an ApiError.
template <class T>
struct Parsed {
  std::optional<T> value;
  ApiError error;
  [[nodiscard]] bool ok() const { return value.has_value(); }
};

enum class JobKind { park, retrieve };

/// Job life cycle. Normal course: queued -> planning -> approaching -> docking
/// -> lifting -> transporting -> lowering -> returning -> done. Any non-terminal
/// state may instead end in failed or cancelled (with a reason); planning and
/// approaching may also go back to queued (re-plan after a restart or a lost
/// robot before the car was touched).
enum class JobState {
  queued, planning, approaching, docking, lifting, transporting, lowering,
  returning, done, failed, cancelled
};

std::string_view to_string(JobKind k);
std::string_view to_string(JobState s);
std::optional<JobKind> job_kind_from(std::string_view s);
std::optional<JobState> job_state_from(std::string_view s);
/// done, failed and cancelled.
bool is_terminal(JobState s);
/// True when the car is (or may be) on the robots: lifting..lowering.
bool car_is_carried(JobState s);
/// The allowed transitions of the job state machine (see JobState).
bool is_valid_transition(JobState from, JobState to);
/// The next state of the normal course (done stays done).
JobState next_normal_state(JobState s);

/// A car: its footprint (metres) and mass (kg). In a park request the
/// mass is optional (0: not declared); the server then assumes one from the
/// footprint (layout::nominal_car_mass_kg), and every view shows the mass
/// the garage carries the car with.
struct CarDims {
  double length_m = 0;
  double width_m = 0;
  double mass_kg = 0;
};

/// POST /api/v1/jobs body.
///  park:     {"kind":"park","plate":"..","car":{"length_m":..,"width_m":..,"mass_kg":..(optional)},
///             "entry_bay":"..","slot":".."(optional)}
///  retrieve: {"kind":"retrieve","plate":"..","exit_bay":".."}
struct JobRequest {
  JobKind kind = JobKind::park;
  std::string plate;
  CarDims car;                      ///< park only
  std::string bay;                  ///< entry bay (park) or exit bay (retrieve)
  std::optional<std::string> slot;  ///< park only, optional
};

/// Syntactic validation: unknown fields, wrong types, missing fields, plate
/// format, finite positive dimensions in a plausible range. Garage-dependent
/// checks (unknown bay, occupied slot...) are the server's.
Parsed<JobRequest> decode_job_request(std::string_view json);
std::string encode(const JobRequest& r);

/// A job as the API shows it.
struct JobView {
  std::int64_t id = 0;
  JobKind kind = JobKind::park;
  std::string plate;
  JobState state = JobState::queued;
  std::string reason;               ///< why it failed / was cancelled / re-planned
  std::string bay;
  std::string slot;                 ///< chosen or requested slot ("" until chosen)
  CarDims car;
  std::string leader;               ///< robot ids once a pair is assigned
  std::string follower;
  double progress = 0;              ///< 0..1 over the whole job
  std::int64_t created_ms = 0;      ///< Unix epoch milliseconds
  std::int64_t updated_ms = 0;
};
std::string encode(const JobView& j);
Parsed<JobView> decode_job_view(std::string_view json);

/// One row of the job's history.
struct JobEventView {
  std::int64_t job_id = 0;
  std::int64_t seq = 0;
  std::optional<JobState> from;     ///< empty for the creation event
  JobState to = JobState::queued;
  std::string reason;
  std::int64_t at_ms = 0;
};

/// GET /api/v1/jobs/{id}: the job and its events.
struct JobDetail {
  JobView job;
  std::vector<JobEventView> events;
};
std::string encode(const JobDetail& d);
Parsed<JobDetail> decode_job_detail(std::string_view json);

/// GET /api/v1/jobs page: {"jobs":[...],"next_cursor":N|null}
struct JobPage {
  std::vector<JobView> jobs;
  std::optional<std::int64_t> next_cursor;
};
std::string encode(const JobPage& p);
Parsed<JobPage> decode_job_page(std::string_view json);

struct Pose2 {
  double x = 0, y = 0, theta = 0;   ///< metres, radians
};

enum class SlotState { free, reserved, occupied };
std::string_view to_string(SlotState s);

struct SlotView {
  std::string id;
  Pose2 pose;                       ///< slot centre and heading
  double length_m = 0, width_m = 0;
  SlotState state = SlotState::free;
  std::string plate;                ///< car in or reserved for the slot
};
std::string encode_slots(const std::vector<SlotView>& s);
Parsed<std::vector<SlotView>> decode_slots(std::string_view json);

/// Where a car stands in the garage. parking: a park job is under way;
/// parked: in its slot; retrieving: a retrieve job is under way; retrieved:
/// delivered at an exit bay; stranded: a job stopped while the car was on
/// the robots (an operator must act).
enum class VehicleState { parking, parked, retrieving, retrieved, stranded };
std::string_view to_string(VehicleState s);
std::optional<VehicleState> vehicle_state_from(std::string_view s);

struct VehicleView {
  std::string plate;
  VehicleState state = VehicleState::parking;
  std::string slot;
  CarDims car;
  std::int64_t job_id = 0;          ///< last job for this car
  std::int64_t updated_ms = 0;
  /// Where the car stands (its centre), when known: parked, where its pair set
  /// it down (measured: the robots' odometry at the lower); stranded, where it
  /// was left.
  std::optional<Pose2> position = std::nullopt;
};
std::string encode(const VehicleView& v);
Parsed<VehicleView> decode_vehicle(std::string_view json);

/// offline: never connected or disconnected; dead: missed its heartbeats.
enum class RobotStatus { offline, idle, busy, stopped, dead };
std::string_view to_string(RobotStatus s);

struct RobotView {
  std::string id;
  RobotStatus status = RobotStatus::offline;
  Pose2 pose;
  std::int64_t job_id = 0;          ///< 0 when none
  std::string role;                 ///< leader / follower / ""
  std::int64_t last_seen_ms = 0;
};
std::string encode_robots(const std::vector<RobotView>& r);
Parsed<std::vector<RobotView>> decode_robots(std::string_view json);

struct BayView {
  std::string id;
  std::string kind;                 ///< entry, exit or both
  Pose2 pose;
  double length_m = 0, width_m = 0; ///< the bay's rectangle around pose
};

/// An oriented rectangle of the garage (wall, pillar, no-go zone).
struct BoxView {
  Pose2 pose;                       ///< centre and heading
  double length_m = 0, width_m = 0; ///< along and across the heading
};

/// A robot's parking place when idle.
struct HomeView {
  std::string id;
  Pose2 pose;
};

/// GET /api/v1/garage: the counts, and the geometry a map needs. The
/// outline is the inside of the outer walls (wall_thickness_m thick).
struct GarageView {
  std::string name;
  double width_m = 0, length_m = 0;
  std::vector<BayView> bays;
  std::size_t slots = 0, free_slots = 0, occupied_slots = 0;
  std::size_t robots = 0;
  double outline_min_x = 0, outline_min_y = 0, outline_max_x = 0, outline_max_y = 0;
  double wall_thickness_m = 0;
  std::vector<BoxView> walls, pillars, no_go;
  std::vector<HomeView> homes;
  double robot_length_m = 0, robot_width_m = 0;  ///< every robot's footprint
};
std::string encode(const GarageView& g);
Parsed<GarageView> decode_garage(std::string_view json);

std::string encode(const ApiError& e);
Parsed<ApiError> decode_error(std::string_view json);

/// One Server-Sent Event of GET /api/v1/events (also the "data" JSON).
/// type "job": a JobView changed; type "robot": a RobotView changed.
struct ChangeEvent {
  std::string type;                 ///< "job" or "robot"
  std::optional<JobView> job;
  std::optional<RobotView> robot;
};
std::string encode(const ChangeEvent& e);
Parsed<ChangeEvent> decode_change_event(std::string_view json);

/// The plain TCP job interface: one JSON object per line, in each direction.
/// Request:  {"id": any, "token": "...", "method": "GET|POST",
///            "path": "/api/v1/...", "body": {...} (optional)}
/// Response: {"id": same, "status": 201, "body": {...}}
/// The body and the status are exactly those of the REST call.
struct LineRequest {
  std::string id_json = "null";     ///< the caller's id, echoed verbatim
  std::string token;
  std::string method;
  std::string path;
  std::string body;                 ///< JSON text, "" when absent
};
Parsed<LineRequest> decode_line_request(std::string_view line);
/// The id of a request line, as JSON text, whenever the line is a JSON object
/// with an "id", even one that decode_line_request refuses; "null" otherwise.
std::string line_request_id(std::string_view line);
std::string encode_line_request(const LineRequest& r);
struct LineResponse {
  std::string id_json = "null";
  int status = 200;
  std::string body;                 ///< JSON text
};
/// Encodes on one line (no newline appended).
std::string encode_line_response(const LineResponse& r);
Parsed<LineResponse> decode_line_response(std::string_view line);

}  // namespace icart::api
