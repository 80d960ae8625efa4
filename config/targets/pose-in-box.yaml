# cubreach ctl reach pose config/targets/pose-in-box.yaml
# A posture of the six modelled arm joints [deg] (shoulder pitch, roll, yaw, elbow, wrist
# pronosupination, wrist pitch) inside the babbling box of config/icub-sim.yaml and
# config/icub-sim-vcan.yaml: the daemon servoes the five hand markers to where its model puts
# them at this posture (apps/cubreachd/reach_target.h).
joints_deg: [-18.0, 50.0, 46.0, 84.0, 24.0, -12.0]
