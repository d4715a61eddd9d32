# control: the paper's controller. Pure maths on fixed-size Eigen types; no
# I/O, no allocation, locks or exceptions inside a control step. Its
# settings' reader (src/settings.cpp, not real-time code) reads JSON text
# through the strict reader of settings/.
icart_add_library(control
  SOURCES src/impedance.cpp src/estimator.cpp src/caster.cpp src/quintic.cpp src/controllers.cpp src/load.cpp src/settings.cpp src/pair_loop.cpp src/pose_filter.cpp
  PUBLIC_DEPS Eigen3::Eigen icart::settings
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
