# A fault scenario for the virtual boards (`cubreach can serve-boards --faults FILE`, or
# `cubreach sim --can IFACE --faults FILE`): times are seconds after the boards start.
events:
  - {at_s: 5.0, action: latency, value: 0.002}        # every board frame 2 ms late
  - {at_s: 10.0, action: drop, value: 0.05}           # 5 % of the board frames lost
  - {at_s: 15.0, action: drop, value: 0.0}
  - {at_s: 15.0, action: corrupt, value: 0.01}        # 1 % truncated and scrambled
  - {at_s: 20.0, action: silence, interface: vcan0, board: 3}   # wrist board stops talking
  - {at_s: 22.0, action: unsilence, interface: vcan0, board: 3}
  - {at_s: 25.0, action: fault_flags, interface: vcan0, board: 2, axis: 1, value: 8}  # overcurrent
  - {at_s: 30.0, action: bus_off, interface: vcan1}
  - {at_s: 31.0, action: restart, interface: vcan1}
