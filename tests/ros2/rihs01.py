#!/usr/bin/env python3
"""RIHS01 type hashes of the ROS 2 messages cubreach uses, computed from their field lists.

An independent reimplementation of ros2/rosidl rosidl_generator_type_description
(calculate_type_hash, extract_full_type_description), as docs/ros2.md describes: the type's
description and its referenced types' (sorted by name), without default values, as
json.dumps(separators=(', ', ': ')), SHA-256, "RIHS01_" + hex.

  rihs01.py                 prints "name hash" per type
  rihs01.py --check FILE    compares with FILE's "name hash" lines; exit 1 on any difference
                            or any type missing from either side
  rihs01.py --tool EXE      the same with what EXE prints (tests/ros2/print_message_types: the
                            C++ table, ros2/message_types.cc)
"""

import hashlib
import json
import subprocess
import sys

# rosidl's FIELD_TYPE ids (type_description_interfaces/msg/FieldType.msg).
NESTED, UINT8, INT32, UINT32, FLOAT64, STRING = 1, 3, 6, 7, 11, 17
UNBOUNDED_SEQUENCE = 144  # added to the element's id

# Each type's fields in .msg order: (name, element type id or a nested type name, is sequence).
TYPES = {
    "builtin_interfaces/msg/Time": [("sec", INT32, False), ("nanosec", UINT32, False)],
    "builtin_interfaces/msg/Duration": [("sec", INT32, False), ("nanosec", UINT32, False)],
    "std_msgs/msg/Header": [("stamp", "builtin_interfaces/msg/Time", False),
                            ("frame_id", STRING, False)],
    "std_msgs/msg/String": [("data", STRING, False)],
    "std_msgs/msg/MultiArrayDimension": [("label", STRING, False), ("size", UINT32, False),
                                         ("stride", UINT32, False)],
    "std_msgs/msg/MultiArrayLayout": [("dim", "std_msgs/msg/MultiArrayDimension", True),
                                      ("data_offset", UINT32, False)],
    "std_msgs/msg/Float64MultiArray": [("layout", "std_msgs/msg/MultiArrayLayout", False),
                                       ("data", FLOAT64, True)],
    "sensor_msgs/msg/JointState": [("header", "std_msgs/msg/Header", False),
                                   ("name", STRING, True), ("position", FLOAT64, True),
                                   ("velocity", FLOAT64, True), ("effort", FLOAT64, True)],
    "sensor_msgs/msg/Image": [("header", "std_msgs/msg/Header", False),
                              ("height", UINT32, False), ("width", UINT32, False),
                              ("encoding", STRING, False), ("is_bigendian", UINT8, False),
                              ("step", UINT32, False), ("data", UINT8, True)],
    "geometry_msgs/msg/Point": [("x", FLOAT64, False), ("y", FLOAT64, False),
                                ("z", FLOAT64, False)],
    "geometry_msgs/msg/PointStamped": [("header", "std_msgs/msg/Header", False),
                                       ("point", "geometry_msgs/msg/Point", False)],
    "trajectory_msgs/msg/JointTrajectoryPoint": [
        ("positions", FLOAT64, True), ("velocities", FLOAT64, True),
        ("accelerations", FLOAT64, True), ("effort", FLOAT64, True),
        ("time_from_start", "builtin_interfaces/msg/Duration", False)],
    "trajectory_msgs/msg/JointTrajectory": [
        ("header", "std_msgs/msg/Header", False), ("joint_names", STRING, True),
        ("points", "trajectory_msgs/msg/JointTrajectoryPoint", True)],
}


def description(type_name):
    fields = []
    for name, element, is_sequence in TYPES[type_name]:
        nested = element if isinstance(element, str) else ""
        type_id = NESTED if nested else element
        if is_sequence:
            type_id += UNBOUNDED_SEQUENCE
        # Key order as rosidl builds the dicts; default_value is dropped before hashing.
        fields.append({"name": name,
                       "type": {"type_id": type_id, "capacity": 0, "string_capacity": 0,
                                "nested_type_name": nested}})
    return {"type_name": type_name, "fields": fields}


def referenced(type_name, seen):
    for _, element, _ in TYPES[type_name]:
        if isinstance(element, str) and element not in seen:
            seen.add(element)
            referenced(element, seen)
    return seen


def type_hash(type_name):
    hashable = {
        "type_description": description(type_name),
        "referenced_type_descriptions": [description(t)
                                         for t in sorted(referenced(type_name, set()))],
    }
    text = json.dumps(hashable, skipkeys=False, ensure_ascii=True, check_circular=True,
                      allow_nan=False, indent=None, separators=(", ", ": "), sort_keys=False)
    return "RIHS01_" + hashlib.sha256(text.encode("utf-8")).hexdigest()


def main(argv):
    ours = {name: type_hash(name) for name in TYPES}
    if len(argv) == 1:
        for name, h in ours.items():
            print(name, h)
        return 0
    if len(argv) != 3 or argv[1] not in ("--check", "--tool"):
        print(__doc__, file=sys.stderr)
        return 2
    if argv[1] == "--tool":
        lines = subprocess.run([argv[2]], check=True, capture_output=True,
                               text=True).stdout.splitlines()
    else:
        with open(argv[2], encoding="utf-8") as f:
            lines = f.read().splitlines()
    theirs = {}
    for line in lines:
        if line.strip():
            name, h = line.split()
            theirs[name] = h
    failures = 0
    for name in sorted(set(ours) | set(theirs)):
        a, b = ours.get(name), theirs.get(name)
        if a != b:
            failures += 1
            print(f"MISMATCH {name}: python {a}, other {b}")
        else:
            print(f"ok {name} {a}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
