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

# Lateral and longitudinal PID: the 10-waypoint plan -> steer, throttle, brake (binary).
# Defaults: V2Xverse team_code/v2x_config.py; the rules are TransFuser / TCP control_pid
# (see runtime/include/s2d/runtime/control/waypoint_controller.hpp). The PIDs step once per
# decision cycle, so their windows count cycles.
control:
  turn:  {kp: 1.0, ki: 0.2, kd: 0.1, window: 5}    # on heading error = aim angle / 90 deg
  speed: {kp: 5.0, ki: 1.0, kd: 0.1, window: 20}   # on clip(desired - speed, 0, clip_delta)
  max_throttle: 0.75      # at most the safety gate's absolute limit, 0.75
  brake_speed_m_s: 0.1    # a plan slower than this means stop: brake
  brake_ratio: 1.1        # brake when speed > 1.1 x desired
  clip_delta_m_s: 0.35
  waypoint_period_s: 0.5  # the planner's waypoints are 0.5 s apart
  aim_time_s: 2.0         # steer toward the plan 2 s ahead (V2Xverse: 0.75 s; see the header)
  aim_distance_m: 12.0    # ... or, when > 0 (the default), 12 m along it (measured in the SIL closed loop)
  command_rate_hz: 50     # CAN command frames per second, holding the newest decision
