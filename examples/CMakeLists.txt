# The examples are a separate project that uses rasr the way an embedding application does:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<rasr install prefix>
cmake_minimum_required(VERSION 3.20)
project(rasr_examples LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

# rasr::io is needed; rasr::navigator exists when rasr was built with LibTorch.
find_package(rasr CONFIG REQUIRED COMPONENTS io OPTIONAL_COMPONENTS navigator)
find_package(Threads REQUIRED)

# Header-only core + released configs: one pair's command from four candidates and a heading.
add_executable(calibrate_pair calibrate_pair.cpp)
target_link_libraries(calibrate_pair PRIVATE rasr::io)

# The per-pair navigator: one pair, and a simulated closed loop.
if(rasr_navigator_FOUND)
  add_executable(navigate_pair navigate_pair.cpp)
  target_link_libraries(navigate_pair PRIVATE rasr::navigator)
  add_executable(simulated_flight simulated_flight.cpp)
  target_link_libraries(simulated_flight PRIVATE rasr::navigator)
  # A camera node (ROS 2 style, no ROS): raw buffers as rasr::ImageView, newest-frame dropping.
  add_executable(ros2_style_node ros2_style_node.cpp)
  target_link_libraries(ros2_style_node PRIVATE rasr::navigator Threads::Threads)
endif()
