#!/usr/bin/python3
"""Writes the AP of `s2d eval perception` runs into a model card (model_card.md and .json).

    card_eval.py CARD_DIR EVAL.json [EVAL.json ...]

Each EVAL.json is the --json output of one run (one policy, its frames, seed and scenario);
the card gets one table row per run, so the weights and what they reach stay together. An
evaluation already in the card is replaced, so the same weights can be scored again.
"""

import json
import os
import sys


def fmt(v):
    return "-" if v is None else f"{v:.3f}"


def scope(j):
    """The routes a run scored: the suite of its seed, or a scenario's instances (seeds 3-7)."""
    name = j["config"]["scenario"]
    if name == "suite":
        return f"suite (seed {j['config']['seed']})"
    seeds = [int(r.rsplit("_seed", 1)[1]) for r in j["routes"].split(",") if "_seed" in r]
    if len(seeds) > 1:  # consecutive: each instance that ends gives way to the next seed's
        return f"{name} (seeds {seeds[0]}-{seeds[-1]})"
    return f"{name} (seed {seeds[0] if seeds else j['config']['seed']})"


def ideal(j, policy):
    return j["policy"] == policy and j["config"]["latency_ms"] == 0


def gain_lines(runs):
    """Per scope: what fusion with ideal communication adds over none, and Where2Comm's part of it."""
    lines = []
    for s in dict.fromkeys(scope(j) for j in runs):
        mine = [j for j in runs if scope(j) == s]
        none = next((j for j in mine if j["policy"] == "none"), None)
        full = next((j for j in mine if ideal(j, "full")), None)
        w2c = next((j for j in mine if ideal(j, "where2comm")), None)
        if not (none and full and w2c):
            continue
        gain = full["composite_ap"] - none["composite_ap"]
        kept = w2c["composite_ap"] - none["composite_ap"]
        share = f"{100 * kept / gain:.0f} %" if gain > 0 else "-"
        ceiling = none.get("with_hidden_found", {}).get("composite_ap")
        bound = "-" if ceiling is None else f"{100 * (ceiling - none['composite_ap']):+.1f}"
        lines.append(f"| {s} | {fmt(none['composite_ap'])} | {fmt(full['composite_ap'])} | {100 * gain:+.1f} | "
                     f"{fmt(w2c['composite_ap'])} | {share} | {100 * w2c['cells_share']:.1f} % | {bound} |")
    if not lines:
        return []
    return ["", "Fusion with ideal communication (0 ms) over no fusion; the last column is what the ego's own "
            "detections gain with a perfect detection added on every box hidden from it (`with_hidden_found`):", "",
            "| routes | none | full | gain (points) | Where2Comm | of the gain | cells sent | every hidden box found |",
            "| --- | --- | --- | --- | --- | --- | --- | --- |"] + lines


def boxes_line(runs):
    """How the runs made their boxes: with the box refinement (config.refine_boxes) or without;
    runs from before it existed have no such key and made the fused decoder's boxes."""
    refined = sum(1 for j in runs if j["config"].get("refine_boxes", False))
    if refined == len(runs):
        return ("Boxes: the fused decoder's, each completed by the supporter that sees it better than the ego "
                "(box refinement; docs/architecture.md, \"Boxes from the agent that sees them\").")
    if refined == 0:
        return "Boxes: the fused decoder's, as decoded (no box refinement)."
    return f"Boxes: with the box refinement in {refined} of {len(runs)} runs (`config.refine_boxes` in model_card.json)."


def row(j):
    ap = j["ap"]
    cells = f"{100 * j['cells_share']:.1f} %"
    ego = j["ego_visible_20"]["ap"]["vehicle"]["0.5"]
    hidden = j["occluded"]["composite_ap"]
    fixed = j["config"]["latency_ms"]  # a number of ms, or the name of the channel model
    if j["policy"] == "none":
        latency = "-"
    elif isinstance(fixed, (int, float)):
        latency = f"{fixed:g} ms"
    else:
        latency = f"{fixed}, mean {j['mean_latency_ms']:.0f} ms"
    return (f"| {j['policy']} | {scope(j)} | {j['frames']} | {latency} | "
            f"{fmt(j['composite_ap'])} | "
            + " | ".join(fmt(ap[c]["0.5"]) for c in ("vehicle", "bicycle", "pedestrian"))
            + f" | {fmt(ego)} | {fmt(hidden)} | {j['bytes_per_frame']:.0f} | {cells} |")


def main():
    if len(sys.argv) < 3:
        raise SystemExit(__doc__)
    card_dir, runs = sys.argv[1], [json.load(open(p, encoding="utf-8")) for p in sys.argv[2:]]
    lines = ["", "## Evaluation (`s2d eval perception`, held-out routes)", "",
             "| policy | routes | frames | latency | composite AP | vehicle AP@0.5 | bicycle AP@0.5 | pedestrian AP@0.5 | "
             "vehicle AP@0.5, ego sees >= 20 points | composite AP, hidden from the ego | bytes/frame | cells sent |",
             "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    lines += [row(j) for j in runs]
    lines += gain_lines(runs)
    lines += ["", "Ground truth: boxes in the ego's grid that some agent's LiDAR hits (hidden: those the ego hits with "
              "< 5 points and another agent with >= 20); composite AP = 0.3 AP@0.3 + "
              "0.3 AP@0.5 + 0.4 AP@0.7, merged over classes 0.4 / 0.4 / 0.2 (docs/architecture.md, "
              "\"Perception evaluation\"). Latency: the DSRC channel model's (its mean over the run's messages) "
              "or fixed by `--latency-ms`; 0 ms with `full` is ideal communication.", "", boxes_line(runs), ""]
    md = os.path.join(card_dir, "model_card.md")
    with open(md, encoding="utf-8") as f:
        text = f.read()
    cut = text.find("\n" + lines[1])
    if cut >= 0:
        text = text[:cut]
    with open(md, "w", encoding="utf-8") as f:
        f.write(text.rstrip("\n") + "\n" + "\n".join(lines))
    path = os.path.join(card_dir, "model_card.json")
    with open(path, encoding="utf-8") as f:
        card = json.load(f)
    card["evaluation"] = runs
    with open(path, "w", encoding="utf-8") as f:
        json.dump(card, f, indent=2)


if __name__ == "__main__":
    main()
