// Prints the C++ table of message types, one "ros_name type_hash" line each, for
// tests/ros2/rihs01.py to compare with the hashes it computes from the field lists.
#include <iostream>

#include "ros2/message_types.h"

int main() {
  for (const cubreach::ros2::MessageType* type : cubreach::ros2::AllMessageTypes()) {
    std::cout << type->ros_name << ' ' << type->type_hash << '\n';
  }
  return 0;
}
