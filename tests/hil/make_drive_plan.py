#!/usr/bin/python3
"""Writes drive.plan, the HIL test's scripted drive (s2d-runtime --plan-file): 40 decision
cycles (4 s) of a planner asking for 5 m/s along a left curve of radius 40 m, while the
recorded ego speed rises from rest at 1.5 m/s^2. Waypoint k lies (k + 1) x 0.5 s ahead at
the planned speed, in the ego frame (x forward, y left). Kept as a file, not generated at
test time, so the drive is a fixed recording that the capture checks refer to.

usage: make_drive_plan.py > drive.plan
"""
import math

CYCLES = 40
PERIOD_S = 0.1
PLAN_SPEED = 5.0
RADIUS_M = 40.0
ACCEL = 1.5

print("# s2d-runtime --plan-file: one decision cycle (100 ms) per line:")
print("#   ego_speed_m_s  x0 y0 ... x9 y9   (ego frame, x forward, y left, metres; 0.5 s apart)")
print(f"# {CYCLES} cycles, plan 5 m/s on a left curve of radius {RADIUS_M:.0f} m; made by make_drive_plan.py")
for k in range(CYCLES):
    speed = min(PLAN_SPEED, ACCEL * k * PERIOD_S)
    values = [speed]
    for w in range(10):
        s = PLAN_SPEED * 0.5 * (w + 1)
        angle = s / RADIUS_M
        values += [RADIUS_M * math.sin(angle), RADIUS_M * (1.0 - math.cos(angle))]
    print(" ".join(f"{v:.3f}" for v in values))
