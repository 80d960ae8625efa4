# cubreachd as bench/daemon/daemon_bench runs it: 1 kHz on the `sim` backend (the ODE world on
# its own thread, paced to the wall clock, the eyes rendered at the scenario's 30 Hz on another),
# logging to a file, recording every cycle, and the vision thread detecting the ball and the
# five markers in every rendered pair (the activities, docs/daemon.md; held, not reaching). The
# driver starts cubreachd in its run folder, so the relative paths below (socket, recordings,
# log, colours) land there; run.sh learns the colours into it (`cubreach demo --colours-only`).
# Another config can be benchmarked the same way: `daemon_bench --config FILE`.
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
cameras:
  backend: robot
vision:
  colors: colors.yaml
  objects:
    - {color: ball, min_likelihood: 0.1, min_area_px: 20}
    - {color: palm, min_likelihood: 0.1, min_area_px: 6}
    - {color: back, min_likelihood: 0.1, min_area_px: 6}
    - {color: fingertips, min_likelihood: 0.1, min_area_px: 6}
    - {color: thumb_side, min_likelihood: 0.1, min_area_px: 6}
    - {color: little_side, min_likelihood: 0.1, min_area_px: 6}
