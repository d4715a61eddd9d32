#pragma once
// The job API as a transport-free function: (method, target, token, body) ->
// (status, JSON body). HTTP and the plain TCP interface both call it, so the
// two share one schema and one auth.
#include <optional>
#include <string>
#include <string_view>

#include "auth.hpp"
#include "engine.hpp"
#include "icart/server/routes.hpp"

namespace icart::server {

struct ApiRequest {
  std::string method;
  std::string target;  ///< path and query
  std::string token;   ///< bearer token, "" if none
  std::string body;
};

class Router {
 public:
  Router(db::Store& store, const GarageModel& garage, Engine& engine, Metrics& metrics,
         TokenAuth& auth, JobCache& cache)
      : store_(store), garage_(garage), engine_(engine), metrics_(metrics), auth_(auth), cache_(cache) {}

  /// Calls done exactly once, maybe later and from another thread.
  void handle(const ApiRequest& r, Reply done);
  /// 401/403 body if the token does not grant `need`, nothing if it does.
  std::optional<std::pair<int, std::string>> check(const std::string& token, Role need);

 private:
  struct TokenRequest;
  void list_tokens(const Reply& done);
  void revoke_token(std::string_view id, const Reply& done);
  void create_token(const std::string& body, const Reply& done);
  static std::optional<std::string> parse_token_request(const std::string& body, TokenRequest& q);

  db::Store& store_;
  const GarageModel& garage_;
  Engine& engine_;
  Metrics& metrics_;
  TokenAuth& auth_;
  JobCache& cache_;
};

}  // namespace icart::server
