# Runtime configuration of the select2drive ECU process (s2d-runtime --config).
# Every key is checked; unknown keys are errors. Times in milliseconds.

cycle:
  period_ms: 100          # the Select2Drive decision cycle (paper: tau = 100 ms)
  warmup_cycles: 10       # run but not measured
  late_threshold_ms: 1.0  # a release woken later than this counts as late

# The budget table: one entry per stage of the cycle, in milliseconds. A stage that runs
# longer is counted as an overrun and its degradation policy is called; an optional stage
# is skipped when it would leave the required stages after it less than their budgets.
stages:
  sense:
    budget_ms: 2.0

memory:
  arena_mib: 64           # every cycle buffer is carved from this at start-up

realtime:
  fifo_priority: 0        # 1..99 requests SCHED_FIFO (needs CAP_SYS_NICE); 0 keeps normal scheduling
  cpus: []                # pin the cycle thread, e.g. [1]
  lock_memory: true       # mlockall; refused without CAP_IPC_LOCK or enough RLIMIT_MEMLOCK
  prefault_stack_kib: 512

logging:
  level: info

lidar:
  max_points: 131072      # capacity of the sweep buffer (a 64-beam 10 Hz unit gives ~120k)
  range_m: 120.0          # |x|, |y| limit of a valid point
  z_min_m: -5.0
  z_max_m: 10.0
  intensity_max: 1.0      # KITTI reflectance is 0..1
  max_age_ms: 200         # a sweep older than this at the sense stage is stale

replay:
  paths: []               # KITTI .bin files or directories; relative to this file
  loop: true
