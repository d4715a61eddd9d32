#!/usr/bin/env python3
"""Writes garages/demo.json and garages/large.json (docs/garage-format.md).

Both use the same module: slots 5.3 x 2.0 m at a 3.4 m pitch (a 1.5 m gap between
neighbouring cars, shared by the robots docking on either side), 7 m aisles (the carried
assembly, 5.0 x 4.0 m, turns in a 6.4 m circle) and 10 m cross aisles at the ends, where
the bays and the robots' homes are. Run it again after changing a number here; the
validator (icart::layout::load_layout) checks the result.
"""
import json
import os

SLOT_L, SLOT_W, PITCH, AISLE, CROSS, MID_CROSS = 5.3, 2.0, 3.4, 7.0, 10.0, 8.0

COMMON = {
    "format": "icart-garage/1",
    "robot": {"length": 2.3, "width": 1.0, "dock_gap": 0.1, "insertion": 0.3,
              "max_speed": 1.0, "max_accel": 0.5, "max_yaw_rate": 0.6, "max_yaw_accel": 0.4},
    "transport": {"max_speed": 0.6, "max_accel": 0.25, "max_yaw_rate": 0.3, "max_yaw_accel": 0.2},
    "max_car": {"length": 5.0, "width": 1.9, "wheelbase": 3.0, "track": 1.6, "mass_kg": 2500},
}


def pose(x, y, deg):
    return {"x": round(x, 3), "y": round(y, 3), "heading_deg": deg}


def build(name, halves, per_half, rows, pillar_lines, no_go, pairs):
    """rows: list of (y_back, facing) with facing +1 (front towards +y) or -1."""
    width = CROSS * 2 + halves * per_half * PITCH + (halves - 1) * MID_CROSS
    slots, pillars = [], []
    x_starts = [CROSS + h * (per_half * PITCH + MID_CROSS) for h in range(halves)]
    for r, (y0, facing) in enumerate(rows):
        yc = y0 + SLOT_L / 2
        letter = chr(ord("A") + r)
        n = 0
        for xs in x_starts:
            for k in range(per_half):
                n += 1
                slots.append({"id": f"{letter}{n:02d}", "pose": pose(xs + PITCH / 2 + k * PITCH, yc, 90 if facing > 0 else -90),
                              "size": [SLOT_L, SLOT_W]})
    for y in pillar_lines:
        for xs in x_starts:
            for k in range(1, per_half, 2):
                pillars.append({"center": [round(xs + k * PITCH, 3), round(y, 3)], "size": [0.6, 0.6]})
    top = rows[-1][0] + SLOT_L + 0.1
    aisles = []
    for (ya, fa), (yb, fb) in zip(rows, rows[1:]):
        if fa > 0 and fb < 0:
            aisles.append((ya + SLOT_L + yb) / 2)
    bays, homes, robots, pair_list = [], [], [], []
    for i, ya in enumerate(aisles[::2] if len(aisles) > 2 else aisles[:1]):
        bays.append({"id": f"IN{i + 1}", "kind": "entry", "pose": pose(CROSS / 2, ya, 90), "size": [6.0, 3.0]})
        bays.append({"id": f"OUT{i + 1}", "kind": "exit", "pose": pose(width - CROSS / 2, ya, 90), "size": [6.0, 3.0]})
    # Homes along the left and right walls, away from the bays' turning circles; the two
    # robots of a pair live side by side, the first half of the pairs on the left wall.
    left_pairs = (pairs + 1) // 2
    ys, y = [], 1.3
    while len(ys) < 2 * left_pairs:
        assert y < top - 1.2, "not enough wall for the homes"
        if all(abs(y - b["pose"]["y"]) > 4.7 for b in bays):
            ys.append(y)
            y += 2.6
        else:
            y += 0.1
    spots = [("L", yy) for yy in ys[: 2 * left_pairs]] + [("R", yy) for yy in ys[: 2 * (pairs - left_pairs)]]
    for i, (side, yy) in enumerate(spots):
        x = 0.9 if side == "L" else width - 0.9
        homes.append({"id": f"H{i + 1}", "pose": pose(x, yy, 90)})
        robots.append({"id": f"R{i + 1}", "home": f"H{i + 1}"})
    for p in range(pairs):
        pair_list.append({"id": f"P{p + 1}", "robots": [f"R{2 * p + 1}", f"R{2 * p + 2}"]})
    doc = {"format": COMMON["format"], "name": name,
           "outline": {"min": [0, 0], "max": [round(width, 3), round(top, 3)], "wall_thickness": 0.3},
           "pillars": pillars, "no_go": no_go, **{k: COMMON[k] for k in ("robot", "transport", "max_car")},
           "slots": slots, "bays": bays, "homes": homes, "robots": robots, "pairs": pair_list}
    return doc


def rows_for(pattern):
    """pattern like '+ -+ -' : rows separated by aisles (' '), back-to-back rows adjacent."""
    rows, y = [], 0.1
    for i, group in enumerate(pattern.split(" ")):
        if i:
            y += AISLE
        for f in group:
            rows.append((y, 1 if f == "+" else -1))
            y += SLOT_L
    return rows


def write(doc, path):
    with open(path, "w") as f:
        f.write("{\n")
        items = list(doc.items())
        for i, (k, v) in enumerate(items):
            comma = "," if i + 1 < len(items) else ""
            if isinstance(v, list) and v:
                f.write(f'  "{k}": [\n')
                for j, e in enumerate(v):
                    f.write("    " + json.dumps(e) + ("," if j + 1 < len(v) else "") + "\n")
                f.write(f"  ]{comma}\n")
            else:
                f.write(f'  "{k}": {json.dumps(v)}{comma}\n')
        f.write("}\n")


here = os.path.dirname(os.path.abspath(__file__))
demo = build("demo", 1, 10, rows_for("+ -"), [], [{"min": [46.0, 0.0], "max": [52.0, 3.0], "reason": "ramp"}], 2)
write(demo, os.path.join(here, "demo.json"))
rows = rows_for("+ -+ -+ -+ -")
large = build("large", 2, 13, rows, [rows[1][0] + SLOT_L, rows[3][0] + SLOT_L, rows[5][0] + SLOT_L], [], 6)
w = large["outline"]["max"][0]
large["no_go"] = [{"min": [w - 4.5, large["outline"]["max"][1] - 4.0], "max": [w, large["outline"]["max"][1]], "reason": "stairs"}]
write(large, os.path.join(here, "large.json"))
print(len(demo["slots"]), "demo slots;", len(large["slots"]), "large slots,", len(large["pillars"]), "pillars")
