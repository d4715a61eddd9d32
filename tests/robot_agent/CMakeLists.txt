icart_add_gtest(test_robot_agent
  SOURCES agent_core_test.cpp link_test.cpp config_test.cpp
  DEPS icart::robot_agent LABELS unit)
# agent_core_test.cpp replaces operator new / delete with malloc / free; in a
# unity batch GCC 12 sees both and reports -Wmismatched-new-delete.
set_target_properties(test_robot_agent PROPERTIES UNITY_BUILD OFF)
# Real processes on loopback, all in lockstep (no wall-clock assertions).
icart_add_gtest(test_agent_processes
  SOURCES processes_test.cpp
  DEPS icart::sim icart::experiment nlohmann_json::nlohmann_json LABELS integration TIMEOUT 300)
add_dependencies(test_agent_processes icart-sim icart-agent icart-experiment)
# Against the real icart-server (built by the full build; skipped if absent).
icart_add_gtest(test_agent_server
  SOURCES server_test.cpp
  DEPS icart::sim nlohmann_json::nlohmann_json LABELS integration TIMEOUT 120)
add_dependencies(test_agent_server icart-sim icart-agent)
icart_add_gtest(test_garage_job
  SOURCES garage_job_test.cpp
  DEPS icart::launch icart::sim icart::layout nlohmann_json::nlohmann_json LABELS integration TIMEOUT 900
  FLAKY GarageJob.ParkThenRetrieveThroughServerSimulatorAndAgents)
add_dependencies(test_garage_job icart-sim icart-agent)
# The garage executor on the simulated garage, stepped in process (lockstep, deterministic).
icart_add_gtest(test_garage_executor
  SOURCES garage_executor_test.cpp
  DEPS icart::robot_agent icart::sim LABELS unit TIMEOUT 120)
# Reconnection to a restarted server: a whole garage through icart::launch
# (server, lockstep simulator, agents), the server SIGKILLed mid-job.
# Needs icart-server (built by the full build; skipped if absent).
icart_add_gtest(test_agent_reconnect
  SOURCES reconnect_test.cpp
  DEPS icart::launch icart::layout nlohmann_json::nlohmann_json LABELS integration TIMEOUT 900)
add_dependencies(test_agent_reconnect icart-sim icart-agent)
# The loop body (GarageExecutor::step through a transport, its telemetry and
# a paced stop) never allocates or locks. It replaces malloc and
# pthread_mutex_lock to count calls; sanitizers interpose those too.
if(NOT ICART_SANITIZE)
  icart_add_gtest(test_agent_realtime
    SOURCES realtime_test.cpp
    DEPS icart::robot_agent icart::sim ${CMAKE_DL_LIBS} LABELS unit realtime)
endif()
# The agent's gains against the pair's linearised loop (docs/control.md).
icart_add_gtest(test_loop_margins SOURCES loop_margins_test.cpp
  DEPS icart::robot_agent icart::layout icart::sim LABELS unit)
