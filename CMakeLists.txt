cmake_minimum_required(VERSION 3.0.2)
project(progetto_esame)

find_package(catkin REQUIRED COMPONENTS
  message_generation
  std_msgs
  geometry_msgs
)

catkin_python_setup()

add_message_files(
  FILES
  odom_msg.msg
  planner_msg.msg
  planner_stamped.msg
  qr_verdict.msg
  slam_scan.msg
)

generate_messages(
  DEPENDENCIES
  std_msgs
  geometry_msgs
)

catkin_package(
  CATKIN_DEPENDS message_runtime std_msgs geometry_msgs
)

# Every executable in nodes/ is a thin rospy node.
file(GLOB _nodes RELATIVE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/nodes/*)
catkin_install_python(PROGRAMS ${_nodes}
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})

install(DIRECTORY launch config urdf maps
  DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})

if(CATKIN_ENABLE_TESTING)
  # Library tests: pytest on test/unit (Debian's catkin has no nose, and catkin has no
  # pytest macro), so `catkin_make run_tests` runs them through catkin's own wrapper,
  # which collects the junit file into test_results like rostest's.
  set(_pytest_xml ${CATKIN_TEST_RESULTS_DIR}/${PROJECT_NAME}/pytest-unit.xml)
  catkin_run_tests_target("pytest" "unit" "pytest-unit.xml"
    COMMAND "${PYTHON_EXECUTABLE} -m pytest ${PROJECT_SOURCE_DIR}/test/unit -q -p no:cacheprovider --junitxml=${_pytest_xml}"
    WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  find_package(rostest REQUIRED)
  # Integration tests: every test/rostest/*.test is a rostest launch file.
  file(GLOB _rostests RELATIVE ${PROJECT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/test/rostest/*.test)
  list(SORT _rostests)
  foreach(_t ${_rostests})
    add_rostest(${_t})
  endforeach()
endif()
