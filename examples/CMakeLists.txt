# The examples, two ways: built with rasr's main build (RASR_BUILD_EXAMPLES, into build/bin), or
# as a separate project that uses an installed rasr the way an embedding application does:
#   cmake -S examples -B build-examples -DCMAKE_PREFIX_PATH=<rasr install prefix>
cmake_minimum_required(VERSION 3.20)
if(NOT TARGET rasr::io)
  project(rasr_examples LANGUAGES CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  # rasr::io is needed; rasr::navigator exists when rasr was built with LibTorch.
  find_package(rasr CONFIG REQUIRED COMPONENTS io OPTIONAL_COMPONENTS navigator)
elseif(TARGET rasr::navigator)
  set(rasr_navigator_FOUND ON)
endif()
find_package(Threads REQUIRED)
# In rasr's own BUILD_SHARED_LIBS build, the examples link the shared library, as an installed
# package's consumers do.
set(navigator rasr::navigator)
if(TARGET rasr::navigator_shared)
  set(navigator rasr::navigator_shared)
endif()

# Header-only core + released configs: one pair's command from four candidates and a heading.
add_executable(calibrate_pair calibrate_pair.cpp)
target_link_libraries(calibrate_pair PRIVATE rasr::io)

# The per-pair navigator: one pair, and a simulated closed loop.
if(rasr_navigator_FOUND)
  add_executable(navigate_pair navigate_pair.cpp)
  target_link_libraries(navigate_pair PRIVATE ${navigator})
  # simulated_flight draws its views with OpenCV, which the shared navigator does not pass on.
  if(NOT TARGET opencv_imgproc)
    include(${rasr_DIR}/rasrFindOpenCV.cmake)
  endif()
  add_executable(simulated_flight simulated_flight.cpp)
  target_link_libraries(simulated_flight PRIVATE ${navigator} opencv_core opencv_imgproc)
  # A camera node (ROS 2 style, no ROS): raw buffers as rasr::ImageView, newest-frame dropping.
  add_executable(ros2_style_node ros2_style_node.cpp)
  target_link_libraries(ros2_style_node PRIVATE ${navigator} Threads::Threads)
endif()

# In rasr's own build: each example's --help, and a run on the fixtures (tests/data).
if(RASR_IS_TOP_LEVEL AND RASR_BUILD_TESTS)
  set(data ${PROJECT_SOURCE_DIR}/tests/data)
  set(heads ${data}/heads/hierarchical.pt ${data}/heads/specialist.pt ${data}/heads/bucket_hybrid.pt
      ${data}/heads/public_mlp.pt)
  set(examples calibrate_pair)
  add_test(NAME example_calibrate_pair COMMAND calibrate_pair)
  # Row 1 of tests/data/calibration/expected/result.txt.
  set_tests_properties(example_calibrate_pair PROPERTIES
    PASS_REGULAR_EXPRESSION "\"heading_deg\": -180\\.000000, \"distance_m\": 92\\.500000")
  if(rasr_navigator_FOUND)
    list(APPEND examples navigate_pair simulated_flight ros2_style_node)
    add_test(NAME example_navigate_pair COMMAND navigate_pair ${data}/mast3r/image_a.png ${data}/mast3r/image_b.png
             ${data}/mast3r/model.pth ${heads} 128)
    set_tests_properties(example_navigate_pair PROPERTIES
      PASS_REGULAR_EXPRESSION "\"heading_deg\": -?[0-9]+\\.[0-9]+, \"distance_m\": -?[0-9]+\\.[0-9]+")
    add_test(NAME example_simulated_flight COMMAND simulated_flight ${data}/mast3r/model.pth ${heads} 128 2)
    set_tests_properties(example_simulated_flight PROPERTIES PASS_REGULAR_EXPRESSION "step 1: command heading")
    add_test(NAME example_ros2_style_node COMMAND ros2_style_node ${data}/mast3r/model.pth ${heads} 128 2)
    set_tests_properties(example_ros2_style_node PROPERTIES PASS_REGULAR_EXPRESSION "published 2: ")
  endif()
  foreach(example IN LISTS examples)
    add_test(NAME example_${example}_help COMMAND ${example} --help)
    set_tests_properties(example_${example}_help PROPERTIES PASS_REGULAR_EXPRESSION "^usage: ")
  endforeach()
endif()
