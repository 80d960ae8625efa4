# kinematics: (added by the simulator issue)
