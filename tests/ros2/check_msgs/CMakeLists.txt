# Test consumer of speed_advisor_msgs: builds against the installed package through its
# CMake config, as a downstream C++ node would. members.hpp is written by build_check.sh
# from whatever .msg files msg/ holds.
cmake_minimum_required(VERSION 3.8)
project(speed_advisor_msgs_check CXX)

find_package(ament_cmake REQUIRED)
find_package(speed_advisor_msgs REQUIRED)

add_executable(check_msgs check_msgs.cpp)
target_compile_features(check_msgs PRIVATE cxx_std_17)
target_compile_options(check_msgs PRIVATE -Wall -Wextra -Werror)
target_include_directories(check_msgs PRIVATE "${CMAKE_CURRENT_SOURCE_DIR}")
# Every generated target: the C and C++ messages and both introspection type supports.
target_link_libraries(check_msgs ${speed_advisor_msgs_TARGETS})

install(TARGETS check_msgs DESTINATION lib/${PROJECT_NAME})
ament_package()
