loop: {period_s: 0.002, overrun_policy: run_immediately}
realtime: {priority: 80, cpu_affinity: [1]}
