# Module 'server': the job engine (scheduler, state machine, group commit),
# REST over Boost.Beast, the plain TCP job interface, the robot gateway.
# Beast/Asio, spdlog and nlohmann_json stay private; public headers speak
# icart::api / icart::layout types.
icart_add_library(server
  SOURCES
    src/auth.cpp
    src/engine.cpp
    src/garage_model.cpp
    src/metrics.cpp
    src/net.cpp
    src/router.cpp
    src/server.cpp
    src/static_files.cpp
    src/telemetry.cpp
    src/telemetry_writer.cpp
    src/plan_view.cpp
  PUBLIC_DEPS icart::api icart::db icart::layout
  PRIVATE_DEPS icart::asio spdlog::spdlog nlohmann_json::nlohmann_json)

# GCC 12 reports -Wnull-dereference inside Asio's inlined scheduler
# (boost/asio/detail/impl/scheduler.ipp) at -O3, and -Wmaybe-uninitialized
# inside Beast's basic_parser (boost::optional) in sanitizer builds: both in
# Boost's code once inlined into ours.
set(ICART_BEAST_WARNING_FIXUPS -Wno-null-dereference -Wno-maybe-uninitialized)
target_compile_options(icart_server PRIVATE ${ICART_BEAST_WARNING_FIXUPS})

# The adapter to the real planner: the only JobPlanner the server has.
target_sources(icart_server PRIVATE src/planner_adapter.cpp)
target_link_libraries(icart_server PRIVATE icart::planner)

icart_add_executable(icart-server
  SOURCES apps/icart_server_main.cpp
  DEPS icart::server CLI11::CLI11 spdlog::spdlog)

# The dashboard (static files in dashboard/) goes to <build>/share/icart/dashboard,
# where icart-server finds it by default (<bin>/../share/icart/dashboard): the
# same layout as an installed prefix.
file(GLOB_RECURSE ICART_DASHBOARD_FILES CONFIGURE_DEPENDS
     ${CMAKE_SOURCE_DIR}/dashboard/*.html ${CMAKE_SOURCE_DIR}/dashboard/*.js
     ${CMAKE_SOURCE_DIR}/dashboard/*.css ${CMAKE_SOURCE_DIR}/dashboard/*.svg)
set(ICART_DASHBOARD_STAMP ${CMAKE_BINARY_DIR}/share/icart/dashboard.stamp)
add_custom_command(OUTPUT ${ICART_DASHBOARD_STAMP}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${CMAKE_BINARY_DIR}/share/icart/dashboard
  COMMAND ${CMAKE_COMMAND} -E make_directory ${CMAKE_BINARY_DIR}/share/icart/dashboard
  COMMAND ${CMAKE_COMMAND} -E copy_directory ${CMAKE_SOURCE_DIR}/dashboard
          ${CMAKE_BINARY_DIR}/share/icart/dashboard
  COMMAND ${CMAKE_COMMAND} -E touch ${ICART_DASHBOARD_STAMP}
  DEPENDS ${ICART_DASHBOARD_FILES}
  COMMENT "Copying the dashboard to share/icart/dashboard")
add_custom_target(icart-dashboard ALL DEPENDS ${ICART_DASHBOARD_STAMP})
add_dependencies(icart-server icart-dashboard)

icart_add_executable(icartctl
  SOURCES apps/icartctl_main.cpp
  DEPS icart::api icart::asio CLI11::CLI11)
target_compile_options(icartctl PRIVATE -Wno-null-dereference -Wno-maybe-uninitialized)

install(TARGETS icart-server icartctl RUNTIME DESTINATION bin)
install(DIRECTORY ${CMAKE_SOURCE_DIR}/dashboard/ DESTINATION share/icart/dashboard)
