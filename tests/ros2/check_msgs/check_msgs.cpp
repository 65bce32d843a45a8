// Uses the generated speed_advisor_msgs C++ types the way a C++ perception node would.
//   check_msgs bump ID SHAPE HEIGHT WIDTH SPACING RAMP COUNT DISTANCE EGO_SPEED CONFIDENCE
//                   FRAME_ID SEC NANOSEC
//     fills a SpeedBump from the arguments and prints it with to_yaml.
//   check_msgs members
//     prints, for every message of the package, "Type: field field ..." as the C++
//     introspection type support reports its members.
// The generated members.hpp is included after print_members.
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <string>

#include "rosidl_typesupport_introspection_cpp/message_introspection.hpp"
#include "speed_advisor_msgs/msg/speed_bump.hpp"

namespace
{

// One line "Type: field field ..." from a message's introspection type support.
void print_members(const char * type, const rosidl_message_type_support_t * support)
{
  const auto * members =
    static_cast<const rosidl_typesupport_introspection_cpp::MessageMembers *>(support->data);
  std::cout << type << ":";
  for (uint32_t i = 0; i < members->member_count_; ++i) {
    std::cout << " " << members->members_[i].name_;
  }
  std::cout << "\n";
}

}  // namespace

// Written by build_check.sh: includes every message's introspection header and defines
// print_all_members(), which calls print_members once per message.
#include "members.hpp"

namespace
{

int members()
{
  print_all_members();
  return 0;
}

int bump(char ** argv)
{
  speed_advisor_msgs::msg::SpeedBump msg;
  // std::stoul and friends throw on a bad argument: the program then fails, which is
  // what a check wants.
  msg.id = static_cast<uint32_t>(std::stoul(argv[0]));
  msg.shape = static_cast<uint8_t>(std::stoul(argv[1]));
  msg.height = std::stod(argv[2]);
  msg.width = std::stod(argv[3]);
  msg.spacing = std::stod(argv[4]);
  msg.ramp = std::stod(argv[5]);
  msg.count = static_cast<uint32_t>(std::stoul(argv[6]));
  msg.distance = std::stod(argv[7]);
  msg.ego_speed = std::stod(argv[8]);
  msg.confidence = std::stof(argv[9]);
  msg.header.frame_id = argv[10];
  msg.header.stamp.sec = static_cast<int32_t>(std::stol(argv[11]));
  msg.header.stamp.nanosec = static_cast<uint32_t>(std::stoul(argv[12]));
  // The constants are part of the generated type too.
  static_assert(speed_advisor_msgs::msg::SpeedBump::SHAPE_HALF_SINE == 1, "SHAPE_HALF_SINE");
  std::cout << speed_advisor_msgs::msg::to_yaml(msg);
  return 0;
}

}  // namespace

int main(int argc, char ** argv)
{
  const std::string command = argc > 1 ? argv[1] : "";
  if (command == "members" && argc == 2) {
    return members();
  }
  if (command == "bump" && argc == 15) {
    return bump(argv + 2);
  }
  std::cerr << "usage: check_msgs members | check_msgs bump ID SHAPE HEIGHT WIDTH SPACING RAMP "
    "COUNT DISTANCE EGO_SPEED CONFIDENCE FRAME_ID SEC NANOSEC\n";
  return 2;
}
