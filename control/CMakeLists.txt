# control: the paper's controller. Pure maths on fixed-size Eigen types; no
# I/O, no allocation, locks or exceptions inside a control step.
icart_add_library(control
  SOURCES src/impedance.cpp src/estimator.cpp src/caster.cpp src/quintic.cpp src/controllers.cpp src/load.cpp
  PUBLIC_DEPS Eigen3::Eigen)
