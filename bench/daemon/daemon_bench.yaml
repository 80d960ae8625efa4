# cubreachd as bench/daemon/daemon_bench runs it: 1 kHz on the `sim` backend (the ODE world on
# its own thread, paced to the wall clock, the eyes rendered at the scenario's 30 Hz on another),
# logging to a file, recording every cycle. The driver starts cubreachd in its run folder, so the
# relative paths below (socket, recordings, log) land there; give any other file an absolute path.
# Another config (e.g. with the vision thread's `cameras:` once cubreachd has it) can be
# benchmarked the same way: `daemon_bench --config FILE`, keeping these three relative paths.
loop:
  period_s: 0.001
realtime:
  # As on the robot (the systemd unit allows LimitRTPRIO=95). Without the privilege the loop
  # runs SCHED_OTHER; the driver then runs cyclictest SCHED_OTHER too, and says so.
  priority: 80
  cpu_affinity: []
logging:
  level: info
  console: false
  file: cubreachd.log
robot:
  backend: sim
  options:
    paced: true
    real_time_factor: 1.0
    render: true
control:
  socket: cubreachd.sock
recording:
  dir: recordings
  every_n_cycles: 1
