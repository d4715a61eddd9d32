#!/usr/bin/env python3
"""Turns icart-bench-transport --json output into the transport envelope's
tables, and writes them between the markers
<!-- transport-envelope:begin --> and <!-- transport-envelope:end --> of each
file given with --into (docs/benchmarks.md). scripts/bench-table.py writes
the same table through tables() below, with every other benchmark's.

  build/bin/icart-bench-transport --json > out/transport.json
  scripts/transport-table.py out/transport.json --into docs/benchmarks.md
"""
import argparse
import json
import re
import sys

BEGIN = "<!-- transport-envelope:begin -->"
END = "<!-- transport-envelope:end -->"
# The targets, as benchmark figures (docs/control.md, "Real masses").
TARGETS = {"stable_fraction": "1", "min_carried_clearance_m": ">= 0.06 m",
           "max_internal_force_ratio": "<= 3 %", "estimation_error_p99_mm": "<= 30 mm"}


def row(name, s):
    return ("| {} | {} | {:.1f} % | {:.0f} / {:.0f} mm | {:.1f} % ({:.0f} N) | {:.1f} cm | {:.2f} deg | {:.0f} mm |"
            .format(name, s["runs"], 100 * s["stable_fraction"], s["estimation_error_p99_mm"],
                    s["estimation_error_max_mm"], 100 * s["max_internal_force_ratio"], s["max_internal_force_N"],
                    100 * s["min_carried_clearance_m"], s["max_body_rotation_deg"], s["placement_error_p99_mm"]))


def tables(d):
    head = ("| mass band or move | runs | stable | estimation error p99 / max | internal force, max (of the weight) "
            "| closest robot to car | body against car, max | placement p99 |\n|---|---|---|---|---|---|---|---|")
    c = d["config"]
    lines = ["`icart-bench-transport --runs {} --seed {}` (carriage {}, gains {}, impedance at the {}, "
             "deflection counted: {}, compensation {}; {:.0f} s of wall time at load {:.1f}):".format(
                 d["runs"], c["seed"], c["carriage"], c["gains"], c.get("impedance_at", "centre"),
                 "yes" if c.get("count_deflection") else "no", c["compensation"], d["wall_s"], d["load1"]),
             "", head, row("**all**", d)]
    for m, s in sorted(d["by_mass"].items(), key=lambda kv: float(kv[0])):
        lines.append(row("{} kg".format(m), s))
    for k, s in d["by_move"].items():
        lines.append(row(k.replace("_", " "), s))
    lines += ["", "Targets: every run stable; {} between robot and car; internal force {}; "
              "estimation error p99 {}.".format(TARGETS["min_carried_clearance_m"],
                                                TARGETS["max_internal_force_ratio"],
                                                TARGETS["estimation_error_p99_mm"])]
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("json", help="icart-bench-transport --json output ('-': stdin)")
    ap.add_argument("--into", nargs="*", default=[], help="files whose marked section is rewritten")
    a = ap.parse_args()
    d = json.load(sys.stdin if a.json == "-" else open(a.json))
    text = tables(d)
    if not a.into:
        print(text)
    for path in a.into:
        src = open(path).read()
        if BEGIN not in src or END not in src:
            sys.exit("{}: no {} ... {} markers".format(path, BEGIN, END))
        new = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _: BEGIN + "\n" + text + "\n" + END, src,
                     flags=re.S)
        open(path, "w").write(new)
    return 0


if __name__ == "__main__":
    sys.exit(main())
