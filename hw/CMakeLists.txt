# hw: the hardware protocol between a robot's hardware and its agent (frames
# of fixed size, encoded and decoded without allocating), and the loopback
# socket helpers of every TCP and UDP link. icart-sim serves it, icart-agent
# speaks it; it depends on no other module.
icart_add_library(hw
  SOURCES src/protocol.cpp src/net.cpp)
