#include "icart/api/messages.hpp"

#include <gtest/gtest.h>

using namespace icart::api;

TEST(JobRequest, ParsesParkWithOptionalSlot) {
  auto p = decode_job_request(
      R"({"kind":"park","plate":"AB-123","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"E1","slot":"S3"})");
  ASSERT_TRUE(p.ok()) << p.error.message;
  EXPECT_EQ(p.value->kind, JobKind::park);
  EXPECT_EQ(p.value->plate, "AB-123");
  EXPECT_DOUBLE_EQ(p.value->car.length_m, 4.5);
  EXPECT_EQ(p.value->bay, "E1");
  EXPECT_EQ(*p.value->slot, "S3");
  // Round trip.
  auto again = decode_job_request(encode(*p.value));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ(*again.value->slot, "S3");
}

// The mass is optional (0: not declared; the server assumes one) and, when
// given, 500 to 3,000 kg.
TEST(JobRequest, TakesAnOptionalCarMassWithinTheGaragesRange) {
  auto none = decode_job_request(R"({"kind":"park","plate":"A","car":{"length_m":4.5,"width_m":1.8},"entry_bay":"E1"})");
  ASSERT_TRUE(none.ok()) << none.error.message;
  EXPECT_EQ(none.value->car.mass_kg, 0.0);
  EXPECT_EQ(encode(*none.value).find("mass_kg"), std::string::npos);
  auto suv = decode_job_request(
      R"({"kind":"park","plate":"A","car":{"length_m":5,"width_m":1.95,"mass_kg":2300},"entry_bay":"E1"})");
  ASSERT_TRUE(suv.ok()) << suv.error.message;
  EXPECT_EQ(suv.value->car.mass_kg, 2300.0);
  EXPECT_EQ(decode_job_request(encode(*suv.value)).value->car.mass_kg, 2300.0);
  for (const char* mass : {"499", "3000.5", "0", "-1"}) {
    auto p = decode_job_request(std::string(R"({"kind":"park","plate":"A","car":{"length_m":4,"width_m":2,"mass_kg":)") +
                                mass + R"(},"entry_bay":"E1"})");
    ASSERT_FALSE(p.ok()) << mass;
    EXPECT_EQ(p.error.code, "invalid_value") << mass;
    EXPECT_EQ(p.error.field, "car.mass_kg") << mass;
  }
  auto text = decode_job_request(R"({"kind":"park","plate":"A","car":{"length_m":4,"width_m":2,"mass_kg":"1t"},"entry_bay":"E1"})");
  EXPECT_EQ(text.error.field, "car.mass_kg");
  EXPECT_EQ(text.error.code, "wrong_type");
}

TEST(Views, AJobAndAVehicleShowTheirCarsMass) {
  JobView j;
  j.kind = JobKind::retrieve;
  j.plate = "SUV-1";
  j.car = {5.0, 1.95, 2300.0};
  auto back = decode_job_view(encode(j));
  ASSERT_TRUE(back.ok()) << back.error.message;
  EXPECT_EQ(back.value->car.mass_kg, 2300.0);
  VehicleView v;
  v.plate = "SUV-1";
  v.car = {5.0, 1.95, 2300.0};
  EXPECT_EQ(decode_vehicle(encode(v)).value->car.mass_kg, 2300.0);
}

TEST(JobRequest, ParsesRetrieve) {
  auto p = decode_job_request(R"({"kind":"retrieve","plate":"AB-123","exit_bay":"X1"})");
  ASSERT_TRUE(p.ok()) << p.error.message;
  EXPECT_EQ(p.value->kind, JobKind::retrieve);
  EXPECT_EQ(p.value->bay, "X1");
}

struct BadCase {
  const char* body;
  const char* code;
  const char* field;
};

TEST(JobRequest, RejectsBadInputNamingTheField) {
  const BadCase cases[] = {
      {R"({"kind":"park","plate":"A","car":{"length_m":4,"width_m":2},"entry_bay":"E1","colour":"red"})",
       "unknown_field", "colour"},
      {R"({"kind":"park","plate":"A","car":{"length_m":4,"width_m":2,"mass":1},"entry_bay":"E1"})",
       "unknown_field", "car.mass"},
      {R"({"kind":"park","plate":7,"car":{"length_m":4,"width_m":2},"entry_bay":"E1"})", "wrong_type",
       "plate"},
      {R"({"kind":"park","plate":"A","car":{"length_m":"4","width_m":2},"entry_bay":"E1"})",
       "wrong_type", "car.length_m"},
      {R"({"kind":"park","plate":"A","car":{"length_m":40,"width_m":2},"entry_bay":"E1"})",
       "invalid_value", "car.length_m"},
      {R"({"kind":"park","plate":"A","entry_bay":"E1"})", "missing_field", "car"},
      {R"({"kind":"park","plate":"a b","car":{"length_m":4,"width_m":2},"entry_bay":"E1"})",
       "invalid_value", "plate"},
      {R"({"kind":"fly","plate":"A"})", "invalid_value", "kind"},
      {R"({"kind":"retrieve","plate":"A","exit_bay":"X1","slot":"S1"})", "unknown_field", "slot"},
      {R"({"kind":"retrieve","plate":"A"})", "missing_field", "exit_bay"},
      {R"({"kind":"park","plate":"A","car":{"length_m":4,"width_m":2},"exit_bay":"X1"})",
       "unknown_field", "exit_bay"},
      {R"([1,2])", "wrong_type", ""},
      {R"({"kind":"park",)", "malformed_json", ""},
  };
  for (const auto& c : cases) {
    auto p = decode_job_request(c.body);
    ASSERT_FALSE(p.ok()) << c.body;
    EXPECT_EQ(p.error.status, 400) << c.body;
    EXPECT_EQ(p.error.code, c.code) << c.body;
    EXPECT_EQ(p.error.field, c.field) << c.body;
  }
}

TEST(Views, AStrandedVehicleCarriesWhereItWasLeft) {
  VehicleView v;
  v.plate = "ST-1";
  v.state = VehicleState::stranded;
  v.car = {4.5, 1.8};
  v.position = Pose2{3.5, 8.9, 1.2};
  auto back = decode_vehicle(encode(v));
  ASSERT_TRUE(back.ok()) << back.error.message;
  ASSERT_TRUE(back.value->position);
  EXPECT_DOUBLE_EQ(back.value->position->x, 3.5);
  EXPECT_DOUBLE_EQ(back.value->position->y, 8.9);
  EXPECT_DOUBLE_EQ(back.value->position->theta, 1.2);
  v.position.reset();
  v.state = VehicleState::parked;
  EXPECT_EQ(encode(v).find("position"), std::string::npos);
  back = decode_vehicle(encode(v));
  ASSERT_TRUE(back.ok());
  EXPECT_FALSE(back.value->position);
}

TEST(Views, RoundTrip) {
  JobView j;
  j.id = 5;
  j.kind = JobKind::park;
  j.plate = "X-1";
  j.state = JobState::transporting;
  j.car = {4, 1.8};
  j.leader = "R1";
  j.progress = 0.5;
  JobDetail d{j, {{5, 1, std::nullopt, JobState::queued, "", 10},
                  {5, 2, JobState::queued, JobState::planning, "", 11}}};
  auto back = decode_job_detail(encode(d));
  ASSERT_TRUE(back.ok()) << back.error.message;
  EXPECT_EQ(back.value->job.state, JobState::transporting);
  EXPECT_EQ(back.value->job.leader, "R1");
  ASSERT_EQ(back.value->events.size(), 2u);
  EXPECT_FALSE(back.value->events[0].from);
  EXPECT_EQ(*back.value->events[1].from, JobState::queued);

  JobPage page{{j, j}, 9};
  auto pb = decode_job_page(encode(page));
  ASSERT_TRUE(pb.ok());
  EXPECT_EQ(pb.value->jobs.size(), 2u);
  EXPECT_EQ(*pb.value->next_cursor, 9);

  ApiError e{409, "slot_occupied", "slot", "S1 is occupied"};
  auto eb = decode_error(encode(e));
  ASSERT_TRUE(eb.ok());
  EXPECT_EQ(eb.value->field, "slot");
}

TEST(StateMachine, NormalCourseAndExits) {
  JobState s = JobState::queued;
  int steps = 0;
  while (s != JobState::done) {
    const JobState n = next_normal_state(s);
    EXPECT_TRUE(is_valid_transition(s, n)) << to_string(s);
    EXPECT_TRUE(is_valid_transition(s, JobState::failed));
    EXPECT_TRUE(is_valid_transition(s, JobState::cancelled));
    s = n;
    ++steps;
  }
  EXPECT_EQ(steps, 8);
  EXPECT_FALSE(is_valid_transition(JobState::done, JobState::failed));
  EXPECT_FALSE(is_valid_transition(JobState::queued, JobState::lifting));
  EXPECT_TRUE(is_valid_transition(JobState::approaching, JobState::queued));
  EXPECT_FALSE(is_valid_transition(JobState::transporting, JobState::queued));
  for (auto st : {"queued", "planning", "approaching", "docking", "lifting", "transporting",
                  "lowering", "returning", "done", "failed", "cancelled"}) {
    EXPECT_EQ(to_string(*job_state_from(st)), st);
  }
}

TEST(LineProtocol, RequestAndResponse) {
  auto q = decode_line_request(
      R"({"id":7,"token":"t","method":"POST","path":"/api/v1/jobs","body":{"kind":"retrieve"}})");
  ASSERT_TRUE(q.ok()) << q.error.message;
  EXPECT_EQ(q.value->id_json, "7");
  EXPECT_EQ(q.value->body, R"({"kind":"retrieve"})");
  EXPECT_FALSE(decode_line_request(R"({"method":"DELETE","path":"/"})").ok());
  EXPECT_FALSE(decode_line_request(R"({"method":"GET","path":"/","extra":1})").ok());
  const std::string line = encode_line_response({"\"a\"", 201, R"({"id":1})"});
  auto r = decode_line_response(line);
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(r.value->status, 201);
  EXPECT_EQ(r.value->id_json, "\"a\"");
  EXPECT_EQ(line.find('\n'), std::string::npos);
}

TEST(Text, Utf8IsTakenOnlyWhenWellFormed) {
  EXPECT_TRUE(valid_utf8(""));
  EXPECT_TRUE(valid_utf8("AB-123"));
  EXPECT_TRUE(valid_utf8("Stra\xC3\x9F" "e \xE2\x82\xAC \xF0\x9F\x9A\x97"));  // 2, 3 and 4 bytes
  EXPECT_TRUE(valid_utf8("\xF4\x8F\xBF\xBF"));                                // U+10FFFF
  EXPECT_FALSE(valid_utf8("\xFF"));
  EXPECT_FALSE(valid_utf8("\x80"));               // a continuation byte alone
  EXPECT_FALSE(valid_utf8("\xC3"));               // cut short
  EXPECT_FALSE(valid_utf8("\xC3\x28"));           // a lead byte without its continuation
  EXPECT_FALSE(valid_utf8("\xC0\xAF"));           // overlong '/'
  EXPECT_FALSE(valid_utf8("\xE0\x80\xAF"));       // overlong '/'
  EXPECT_FALSE(valid_utf8("\xED\xA0\x80"));       // a surrogate
  EXPECT_FALSE(valid_utf8("\xF4\x90\x80\x80"));   // beyond U+10FFFF
}

// An error quoting what a client sent is always sent: bytes that are not
// UTF-8 come out as U+FFFD instead of making the encoder throw.
TEST(Text, AnErrorQuotingBytesThatAreNotUtf8IsStillEncoded) {
  std::string body;
  ASSERT_NO_THROW(body = encode(ApiError{404, "vehicle_not_found", "plate", "no car \xFF\xFE"}));
  auto e = decode_error(body);
  ASSERT_TRUE(e.ok()) << body;
  EXPECT_EQ(e.value->message, "no car \xEF\xBF\xBD\xEF\xBF\xBD");
}

TEST(Text, ARequestThatIsNotUtf8IsMalformedJson) {
  const auto q = decode_line_request("{\"id\":1,\"method\":\"GET\",\"path\":\"/\xFF\"}");
  ASSERT_FALSE(q.ok());
  EXPECT_EQ(q.error.status, 400);
  EXPECT_EQ(q.error.code, "malformed_json");
  EXPECT_EQ(q.error.message, "not valid UTF-8");
  EXPECT_EQ(decode_job_request("{\"kind\":\"park\",\"plate\":\"\xFF\"}").error.code, "malformed_json");
}

TEST(LineProtocol, ARefusedLineKeepsItsId) {
  EXPECT_EQ(line_request_id(R"({"id":7,"method":"DELETE","path":"/"})"), "7");
  EXPECT_EQ(line_request_id(R"({"id":"a-1","verb":"GET"})"), "\"a-1\"");
  EXPECT_EQ(line_request_id(R"({"id":{"n":1},"method":"GET"})"), R"({"n":1})");
  EXPECT_EQ(line_request_id(R"({"method":"DELETE","path":"/"})"), "null");
  EXPECT_EQ(line_request_id("[7]"), "null");
  EXPECT_EQ(line_request_id("not json"), "null");
}
