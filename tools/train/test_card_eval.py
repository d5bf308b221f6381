#!/usr/bin/python3
"""Self-check of card_eval.py: each run's row names the routes it scored (the suite of its seed,
or the consecutive seeds of a scenario's instances), and the gain table takes `full` and
Where2Comm at 0 ms against `none` of the same routes, never a run under latency, with the
ceiling `none` reaches when every hidden box is found; and the card says how the runs made
their boxes (with the box refinement or without).

    /usr/bin/python3 tools/train/test_card_eval.py      # exit status 0 when every check passes
"""

import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(HERE, "..", "python"))
import card_eval as ce  # noqa: E402
from self_check import check, report  # noqa: E402


def run(policy, scenario, routes, composite, latency=0.0, cells=1.0):
    return {"policy": policy, "composite_ap": composite, "cells_share": cells, "routes": routes,
            "config": {"scenario": scenario, "seed": 3, "latency_ms": latency}}


def main():
    crossing = ",".join(f"pedestrian_crossing_seed{s}" for s in range(3, 8))
    check("a scenario's instances are named by their seeds",
          ce.scope(run("none", "pedestrian_crossing", crossing, 0.6)) == "pedestrian_crossing (seeds 3-7)")
    check("one instance is named by its seed",
          ce.scope(run("none", "bicycle_overtaking", "bicycle_overtaking_seed3", 0.5)) == "bicycle_overtaking (seed 3)")
    check("the suite is named by its seed", ce.scope(run("none", "suite", "route_00,route_01", 0.4)) == "suite (seed 3)")
    runs = [dict(run("none", "pedestrian_crossing", crossing, 0.620), with_hidden_found={"composite_ap": 0.683}),
            run("full", "pedestrian_crossing", crossing, 0.600, latency="DSRC"),
            run("full", "pedestrian_crossing", crossing, 0.665),
            run("where2comm", "pedestrian_crossing", crossing, 0.660, cells=0.017),
            run("none", "suite", "route_00", 0.455),
            run("full", "suite", "route_00", 0.776)]
    lines = ce.gain_lines(runs)
    rows = [line for line in lines if line.startswith("| pedestrian_crossing") or line.startswith("| suite")]
    check("the gain table has a row per scope with none, full and Where2Comm at 0 ms", len(rows) == 1, str(rows))
    check("the gain is full at 0 ms over none, Where2Comm's share of it beside",
          rows[:1] == ["| pedestrian_crossing (seeds 3-7) | 0.620 | 0.665 | +4.5 | 0.660 | 89 % | 1.7 % | +6.3 |"], str(rows))
    check("no gain table without a scope that has all three", ce.gain_lines(runs[4:]) == [])
    refined = [dict(j, config=dict(j["config"], refine_boxes=True)) for j in runs]
    check("the card says when every run refined its boxes", "completed by the supporter" in ce.boxes_line(refined))
    check("runs without the key made the fused decoder's boxes", "no box refinement" in ce.boxes_line(runs))
    check("a mix is counted", "in 2 of 6 runs" in ce.boxes_line(refined[:2] + runs[2:]), ce.boxes_line(refined[:2] + runs[2:]))
    return report()


if __name__ == "__main__":
    sys.exit(main())
