# Third-party dependencies, all from Debian 12 packages (see scripts/install-deps.sh).
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(CLI11 REQUIRED)
find_package(SQLite3 REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(fcl REQUIRED)
# libcrypto for SHA-256/HMAC (api/); found here, where every module that
# links icart::api (PRIVATE, but a static library) can see the target.
find_package(OpenSSL 3.0 REQUIRED COMPONENTS Crypto)

# OMPL 1.5.2 on Debian ships no imported target and a broken ompl.pc
# (../shared/notes/ompl-fcl-on-debian12.md): wrap the config variables.
# Its config also appends libboost_{serialization,filesystem,system}.so to
# OMPL_LIBRARIES, whose unversioned links exist only with Boost's -dev
# packages; libompl.so records its own Boost dependencies, so link just the
# library find_library found (the cache entry).
find_package(ompl REQUIRED)
if(NOT TARGET icart::ompl)
  add_library(icart::ompl INTERFACE IMPORTED GLOBAL)
  set_target_properties(icart::ompl PROPERTIES
    INTERFACE_INCLUDE_DIRECTORIES "${OMPL_INCLUDE_DIRS}"
    INTERFACE_LINK_LIBRARIES "$CACHE{OMPL_LIBRARIES}")
endif()

# Boost.Asio/Beast are header-only here; one target carries the defines we want.
if(NOT TARGET icart::asio)
  add_library(icart::asio INTERFACE IMPORTED GLOBAL)
  set_target_properties(icart::asio PROPERTIES
    INTERFACE_LINK_LIBRARIES "Boost::headers;Threads::Threads"
    INTERFACE_COMPILE_DEFINITIONS "BOOST_ASIO_NO_DEPRECATED;BOOST_BEAST_USE_STD_STRING_VIEW")
endif()

if(ICART_BUILD_TESTS)
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()
if(ICART_BUILD_BENCH)
  find_package(benchmark REQUIRED)
endif()
