#include "router.hpp"

#include "percent_decode.hpp"
#include "telemetry.hpp"

#include <nlohmann/json.hpp>

#include <charconv>
#include <map>

namespace icart::server {
using api::JobState;
using nlohmann::json;

namespace {
std::string err(int status, const char* code, const std::string& field, const std::string& msg) {
  return api::encode(api::ApiError{status, code, field, msg});
}

std::vector<std::string_view> split_path(std::string_view p) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < p.size()) {
    if (p[i] == '/') {
      ++i;
      continue;
    }
    const std::size_t j = p.find('/', i);
    const std::size_t end = j == std::string_view::npos ? p.size() : j;
    out.push_back(p.substr(i, end - i));
    i = end;
  }
  return out;
}

/// A token as the API shows it: never its secret nor its hash.
json token_json(const db::TokenRow& t) {
  return json{{"id", t.id},
              {"role", t.role},
              {"label", t.label},
              {"created_ms", t.created_ms},
              {"expires_ms", t.expires_ms ? json(*t.expires_ms) : json(nullptr)},
              {"expired", expired(t.expires_ms, db::now_ms())}};
}

/// POST /tokens' expires_in_s: sets the lifetime, or is the error to answer.
std::optional<std::string> read_lifetime(const json& e, std::optional<std::int64_t>& lifetime_s) {
  if (!e.is_number_integer()) return err(400, "wrong_type", "expires_in_s", "must be an integer (s)");
  const bool too_big = e.is_number_unsigned() && e.get<std::uint64_t>() > kMaxTokenLifetimeS;
  if (too_big || !valid_lifetime(e.get<std::int64_t>())) {
    return err(400, "invalid_value", "expires_in_s",
               "must be 1 to " + std::to_string(kMaxTokenLifetimeS) + " s (10 years)");
  }
  lifetime_s = e.get<std::int64_t>();
  return std::nullopt;
}

std::optional<std::int64_t> parse_int(std::string_view s) {
  std::int64_t v = 0;
  auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
  if (ec != std::errc() || ptr != s.data() + s.size()) return std::nullopt;
  return v;
}
}  // namespace

const std::vector<RouteInfo>& routes() {
  static const std::vector<RouteInfo> r = {
      {"POST", "/api/v1/jobs", "operator"},
      {"GET", "/api/v1/jobs", "viewer"},
      {"GET", "/api/v1/jobs/{id}", "viewer"},
      {"POST", "/api/v1/jobs/{id}/cancel", "operator"},
      {"GET", "/api/v1/jobs/{id}/telemetry", "viewer"},
      {"GET", "/api/v1/jobs/{id}/plan", "viewer"},
      {"GET", "/api/v1/slots", "viewer"},
      {"GET", "/api/v1/vehicles/{plate}", "viewer"},
      {"POST", "/api/v1/vehicles/{plate}/clear", "admin"},
      {"GET", "/api/v1/robots", "viewer"},
      {"GET", "/api/v1/garage", "viewer"},
      {"GET", "/api/v1/events", "viewer"},
      {"GET", "/api/v1/tokens", "admin"},
      {"POST", "/api/v1/tokens", "admin"},
      {"DELETE", "/api/v1/tokens/{id}", "admin"},
      {"GET", "/healthz", ""},
      {"GET", "/metrics", ""},
  };
  return r;
}

std::optional<std::pair<int, std::string>> Router::check(const std::string& token, Role need) {
  if (token.empty()) {
    return std::pair{401, err(401, "unauthenticated", "Authorization", "a bearer token is required")};
  }
  auto role = auth_.lookup(token);
  if (!role) {
    return std::pair{401, err(401, "unauthenticated", "Authorization", "unknown, revoked or expired token")};
  }
  if (static_cast<int>(*role) < static_cast<int>(need)) {
    return std::pair{403, err(403, "forbidden", "Authorization",
                              std::string("this call needs the ") + to_string(need) + " role")};
  }
  return std::nullopt;
}

void Router::handle(const ApiRequest& r, Reply done) {
  if (!api::valid_utf8(r.target)) {
    return done(400, err(400, "invalid_value", "path", "the request's path is not valid UTF-8"));
  }
  std::string_view target = r.target;
  std::string_view query;
  if (auto q = target.find('?'); q != std::string_view::npos) {
    query = target.substr(q + 1);
    target = target.substr(0, q);
  }
  const auto seg = split_path(target);
  const bool get = r.method == "GET", post = r.method == "POST";
  auto need = [&](Role role) {
    if (auto bad = check(r.token, role)) {
      done(bad->first, std::move(bad->second));
      return false;
    }
    return true;
  };
  auto method_not_allowed = [&] {
    done(405, err(405, "method_not_allowed", "", r.method + " is not allowed on " + std::string(target)));
  };

  if (seg.size() == 1 && seg[0] == "healthz") {
    if (!get) return method_not_allowed();
    json h{{"status", engine_.running() ? "ok" : "starting"},
           {"schema_version", store_.schema_version()},
           {"pending_submissions", engine_.pending_submissions()}};
    return done(engine_.running() ? 200 : 503, h.dump());
  }
  if (seg.size() == 1 && seg[0] == "metrics") {
    if (!get) return method_not_allowed();
    return done(200, metrics_.render(store_));
  }
  if (seg.size() < 3 || seg[0] != "api" || seg[1] != "v1") {
    return done(404, err(404, "not_found", "", "no such route: " + std::string(target)));
  }
  const std::string_view res = seg[2];

  // Query parameters, each known to its route.
  std::map<std::string, std::string> params;
  if (!query.empty()) {
    std::size_t i = 0;
    while (i <= query.size()) {
      const std::size_t j = std::min(query.find('&', i), query.size());
      const std::string_view kv = query.substr(i, j - i);
      if (!kv.empty()) {
        const std::size_t eq = kv.find('=');
        auto k = percent_decode(kv.substr(0, eq), true);
        auto v = percent_decode(eq == std::string_view::npos ? "" : kv.substr(eq + 1), true);
        if (!k) return done(400, err(400, "invalid_value", "query", "a parameter's name is not percent-encoded UTF-8"));
        if (!v) return done(400, err(400, "invalid_value", *k, "not percent-encoded UTF-8"));
        params[*k] = *v;
      }
      i = j + 1;
    }
  }
  auto only_params = [&](std::initializer_list<const char*> allowed) {
    for (const auto& [k, v] : params) {
      bool ok = false;
      for (const char* a : allowed) ok = ok || k == a;
      if (!ok) {
        done(400, err(400, "unknown_field", k, "unknown query parameter"));
        return false;
      }
    }
    return true;
  };

  if (res == "jobs" && seg.size() == 3) {
    if (post) {
      if (!need(Role::operator_) || !only_params({})) return;
      auto q = api::decode_job_request(r.body);
      if (!q.ok()) return done(q.error.status, api::encode(q.error));
      return engine_.submit(std::move(*q.value), std::move(done));
    }
    if (!get) return method_not_allowed();
    if (!need(Role::viewer) || !only_params({"state", "plate", "cursor", "limit"})) return;
    db::JobFilter f;
    if (auto it = params.find("state"); it != params.end()) {
      f.state = api::job_state_from(it->second);
      if (!f.state) return done(400, err(400, "invalid_value", "state", "unknown job state"));
    }
    if (auto it = params.find("plate"); it != params.end()) f.plate = it->second;
    if (auto it = params.find("cursor"); it != params.end()) {
      auto c = parse_int(it->second);
      if (!c || *c < 0) return done(400, err(400, "invalid_value", "cursor", "must be a job id >= 0"));
      f.after_id = *c;
    }
    if (auto it = params.find("limit"); it != params.end()) {
      auto l = parse_int(it->second);
      if (!l || *l < 1 || *l > 500) return done(400, err(400, "invalid_value", "limit", "must be 1..500"));
      f.limit = static_cast<int>(*l);
    }
    api::JobPage page;
    page.jobs = store_.jobs(f);
    if (static_cast<int>(page.jobs.size()) == f.limit) page.next_cursor = page.jobs.back().id;
    return done(200, api::encode(page));
  }
  if (res == "jobs" && (seg.size() == 4 || seg.size() == 5)) {
    auto id = parse_int(seg[3]);
    const bool cancel = seg.size() == 5 && seg[4] == "cancel";
    const bool telemetry = seg.size() == 5 && seg[4] == "telemetry";
    const bool plan = seg.size() == 5 && seg[4] == "plan";
    if (seg.size() == 5 && !cancel && !telemetry && !plan) {
      return done(404, err(404, "not_found", "", "no such route: " + std::string(target)));
    }
    if (!cancel && !get) return method_not_allowed();
    if (cancel && !post) return method_not_allowed();
    if (!need(cancel ? Role::operator_ : Role::viewer) || !only_params({})) return;
    if (!id || *id <= 0) return done(400, err(400, "invalid_value", "id", "job id must be a positive integer"));
    if (cancel) return engine_.cancel(*id, std::move(done));
    if (plan) {
      if (!store_.job(*id)) return done(404, err(404, "job_not_found", "id", "no job " + std::to_string(*id)));
      return engine_.plan(*id, std::move(done));
    }
    if (telemetry) {
      if (!store_.job(*id)) return done(404, err(404, "job_not_found", "id", "no job " + std::to_string(*id)));
      return done(200, telemetry_json(*id, store_.telemetry(*id)));
    }
    if (auto hit = cache_.get(*id)) return done(200, std::move(*hit));
    const auto gen = cache_.generation();
    auto j = store_.job(*id);
    if (!j) return done(404, err(404, "job_not_found", "id", "no job " + std::to_string(*id)));
    api::JobDetail d{*j, store_.job_events(*id)};
    std::string body = api::encode(d);
    cache_.put(*id, body, gen);
    return done(200, std::move(body));
  }
  if (res == "slots" && seg.size() == 3) {
    if (!get) return method_not_allowed();
    if (!need(Role::viewer) || !only_params({})) return;
    std::vector<api::SlotView> out;
    for (const auto& s : store_.slots()) {
      out.push_back(api::SlotView{s.id, s.pose, s.length_m, s.width_m, s.state, s.plate});
    }
    return done(200, api::encode_slots(out));
  }
  if (res == "vehicles" && seg.size() == 4) {
    if (!get) return method_not_allowed();
    if (!need(Role::viewer) || !only_params({})) return;
    auto plate = percent_decode(seg[3], false);
    if (!plate) return done(400, err(400, "invalid_value", "plate", "malformed plate: not percent-encoded UTF-8"));
    auto v = store_.vehicle(*plate);
    if (!v) return done(404, err(404, "vehicle_not_found", "plate", "no car " + *plate));
    if (v->state == api::VehicleState::stranded) {
      for (const auto& c : store_.stranded_cars())
        if (c.plate == *plate) v->position = c.pose;
    }
    return done(200, api::encode(*v));
  }
  if (res == "vehicles" && seg.size() == 5 && seg[4] == "clear") {
    if (!post) return method_not_allowed();
    if (!need(Role::admin) || !only_params({})) return;
    auto plate = percent_decode(seg[3], false);
    if (!plate) return done(400, err(400, "invalid_value", "plate", "malformed plate: not percent-encoded UTF-8"));
    std::optional<std::string> slot;
    if (!r.body.empty()) {
      json b = json::parse(r.body, nullptr, false);
      if (b.is_discarded()) return done(400, err(400, "malformed_json", "", "body is not valid JSON"));
      if (!b.is_object()) return done(400, err(400, "wrong_type", "", "must be a JSON object"));
      for (auto it = b.begin(); it != b.end(); ++it) {
        if (it.key() != "slot") return done(400, err(400, "unknown_field", it.key(), "unknown field"));
      }
      if (b.contains("slot")) {
        if (!b["slot"].is_string()) return done(400, err(400, "wrong_type", "slot", "must be a string"));
        slot = b["slot"].get<std::string>();
      }
    }
    return engine_.clear_stranded(*plate, std::move(slot), std::move(done));
  }
  if (res == "robots" && seg.size() == 3) {
    if (!get) return method_not_allowed();
    if (!need(Role::viewer) || !only_params({})) return;
    return done(200, api::encode_robots(engine_.robots()));
  }
  if (res == "garage" && seg.size() == 3) {
    if (!get) return method_not_allowed();
    if (!need(Role::viewer) || !only_params({})) return;
    api::GarageView g;
    g.name = garage_.name;
    g.width_m = garage_.width_m;
    g.length_m = garage_.length_m;
    const auto& L = garage_.layout;
    for (const auto& b : garage_.bays) {
      const auto* lb = L.find_bay(b.id);
      g.bays.push_back(api::BayView{b.id, b.kind, b.pose, lb ? lb->length : 0.0, lb ? lb->width : 0.0});
    }
    g.outline_min_x = L.outline_min.x;
    g.outline_min_y = L.outline_min.y;
    g.outline_max_x = L.outline_max.x;
    g.outline_max_y = L.outline_max.y;
    g.wall_thickness_m = L.wall_thickness;
    auto boxes = [](const std::vector<layout::Box>& v) {
      std::vector<api::BoxView> out;
      for (const auto& b : v) out.push_back(api::BoxView{to_api(b.pose), b.length, b.width});
      return out;
    };
    g.walls = boxes(L.walls);
    g.pillars = boxes(L.pillars);
    g.no_go = boxes(L.no_go);
    for (const auto& h : L.homes) g.homes.push_back(api::HomeView{h.id, to_api(h.pose)});
    g.robot_length_m = L.robot.length;
    g.robot_width_m = L.robot.width;
    for (const auto& s : store_.slots()) {
      ++g.slots;
      if (s.state == api::SlotState::free) ++g.free_slots;
      if (s.state == api::SlotState::occupied) ++g.occupied_slots;
    }
    g.robots = garage_.robots.size();
    return done(200, api::encode(g));
  }
  if (res == "tokens" && (seg.size() == 3 || seg.size() == 4)) {
    const bool one = seg.size() == 4;
    if (one ? r.method != "DELETE" : !get && !post) return method_not_allowed();
    if (!need(Role::admin) || !only_params({})) return;
    if (one) return revoke_token(seg[3], done);
    return get ? list_tokens(done) : create_token(r.body, done);
  }
  if (res == "events" && seg.size() == 3) {
    return done(400, err(400, "unsupported", "", "the event stream is served over HTTP (SSE) only"));
  }
  done(404, err(404, "not_found", "", "no such route: " + std::string(target)));
}

void Router::list_tokens(const Reply& done) {
  json list = json::array();
  for (const auto& t : store_.tokens()) list.push_back(token_json(t));
  done(200, json{{"tokens", list}}.dump());
}

void Router::revoke_token(std::string_view id_text, const Reply& done) {
  const auto id = parse_int(id_text);
  if (!id || *id <= 0) return done(400, err(400, "invalid_value", "id", "token id must be a positive integer"));
  const auto row = store_.token(*id);
  if (!row || !auth_.revoke(*id)) {
    return done(404, err(404, "token_not_found", "id", "no token " + std::to_string(*id)));
  }
  done(200, token_json(*row).dump());
}

/// The body's fields or the error to answer (and nothing is created).
struct Router::TokenRequest {
  Role role = Role::viewer;
  std::string label;
  std::optional<std::int64_t> expires_in_s;
};

std::optional<std::string> Router::parse_token_request(const std::string& body, TokenRequest& q) {
  json b = json::parse(body, nullptr, false);
  if (b.is_discarded()) return err(400, "malformed_json", "", "body is not valid JSON");
  if (!b.is_object()) return err(400, "wrong_type", "", "must be a JSON object");
  for (auto it = b.begin(); it != b.end(); ++it) {
    if (it.key() != "role" && it.key() != "label" && it.key() != "expires_in_s") {
      return err(400, "unknown_field", it.key(), "unknown field");
    }
  }
  if (!b.contains("role") || !b["role"].is_string()) {
    return err(400, b.contains("role") ? "wrong_type" : "missing_field", "role",
               "role must be viewer, operator or admin");
  }
  auto role = role_from(b["role"].get<std::string>());
  if (!role) return err(400, "invalid_value", "role", "role must be viewer, operator or admin");
  q.role = *role;
  if (b.contains("label")) {
    if (!b["label"].is_string()) return err(400, "wrong_type", "label", "must be a string");
    q.label = b["label"].get<std::string>();
  }
  if (b.contains("expires_in_s")) return read_lifetime(b["expires_in_s"], q.expires_in_s);
  return std::nullopt;
}

void Router::create_token(const std::string& body, const Reply& done) {
  TokenRequest q;
  if (auto bad = parse_token_request(body, q)) return done(400, std::move(*bad));
  const auto t = TokenAuth::create(store_, q.role, q.label, q.expires_in_s);
  json out = token_json(t.row);
  out["token"] = t.token;
  done(201, out.dump());
}

}  // namespace icart::server
