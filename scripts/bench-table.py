#!/usr/bin/env python3
"""Runs the benchmarks and turns the JSON they print into tables: a summary
between <!-- bench-summary:begin --> and <!-- bench-summary:end --> (README.md)
and one fuller table per benchmark between <!-- bench:NAME:begin --> and
<!-- bench:NAME:end --> (docs/benchmarks.md; the transport envelope goes
between scripts/transport-table.py's own markers, written by its code).

  scripts/bench-table.py run [NAME ...] [-- extra options for that one benchmark]
      runs build/bin's benchmarks (default: every one but garage) and keeps
      each one's output in out/bench/NAME.json with the command, the machine,
      the load average before and after and the wall time
  scripts/bench-table.py write [--json NAME=FILE ...] [--into README.md docs/benchmarks.md]
      writes the tables from out/bench/ (and from FILE, a benchmark's own
      --json output or a file 'run' wrote, e.g. --json garage=garage.json);
      a benchmark with no output is marked "not measured in this table's run"

Names: control planner api sim transport transport-improved margins margins-improved garage.
Run it from the repository root (the benchmarks read garages/ from there).
Python 3 standard library only.
"""
import argparse
import importlib.util
import json
import os
import re
import shlex
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NOT_MEASURED = "not measured in this table's run"

# name: (program, default options, a timing?). Each takes seconds to a minute or two on
# a shared 2-core machine but garage (a whole garage per pair count), run only when named.
BENCHES = {
    "control": ("icart-bench-control", ["--benchmark_format=json"], True),
    "planner": ("icart-bench-planner", ["--jobs", "200", "--seed", "7", "--occupancy", "0.7"], True),
    "api": ("icart-bench-api", ["--duration", "5"], True),
    "sim": ("icart-bench-sim", [], True),
    "transport": ("icart-bench-transport", ["--runs", "500", "--seed", "1", "--json"], True),
    "transport-improved": ("icart-bench-transport", ["--runs", "500", "--seed", "1", "--json", "--compensation", "improved"],
                           True),
    "margins": ("icart-margins", ["--json"], False),
    "margins-improved": ("icart-margins", ["--json", "--compensation", "improved"], False),
    "garage": ("icart-bench-garage", ["--pairs", "1", "2", "4", "6", "--cars-per-pair", "3"], True),
}
QUICK = [n for n in BENCHES if n != "garage"]


def transport_table():
    """scripts/transport-table.py's tables(): one generator for the envelope."""
    spec = importlib.util.spec_from_file_location("transport_table", os.path.join(ROOT, "scripts", "transport-table.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def loadavg():
    with open("/proc/loadavg") as f:
        return [float(x) for x in f.read().split()[:3]]


def machine():
    model, mem = "?", None
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
        with open("/proc/meminfo") as f:
            mem = round(int(f.readline().split()[1]) / 2**20)
    except (OSError, ValueError, IndexError):
        mem = None
    return {"cpus": os.cpu_count(), "cpu_model": model, "memory_gib": mem}


def run(names, extra, bin_dir, out_dir):
    os.makedirs(out_dir, exist_ok=True)
    status = 0
    for name in names:
        prog, args, _ = BENCHES[name]
        cmd = [os.path.join(bin_dir, prog)] + (extra if extra else args)
        shown = " ".join(shlex.quote(c) for c in [os.path.relpath(cmd[0], ROOT)] + cmd[1:])
        env = dict(os.environ, ICART_SOURCE_DIR=ROOT)
        print("== " + shown, file=sys.stderr, flush=True)
        before, t0 = loadavg(), time.monotonic()
        p = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, text=True)
        wall, after = time.monotonic() - t0, loadavg()
        try:
            output = json.loads(p.stdout)
        except ValueError:
            print("{}: exit {}, no JSON on stdout; nothing kept".format(name, p.returncode), file=sys.stderr)
            status = 1
            continue
        rec = {"bench": name, "command": shown, "exit_code": p.returncode, "machine": machine(),
               "load_before": before, "load_after": after, "wall_s": round(wall, 1), "output": output}
        with open(os.path.join(out_dir, name + ".json"), "w") as f:
            json.dump(rec, f, indent=1)
        print("{}: exit {}, {:.0f} s, load {} -> {}".format(name, p.returncode, wall, before[0], after[0]),
              file=sys.stderr)
    return status


def record(name, path):
    """A file 'run' wrote, or a benchmark's own output (its load from the JSON, if it has one)."""
    with open(path) as f:
        d = json.load(f)
    if isinstance(d, dict) and "output" in d and "command" in d:
        return d
    load = None
    if isinstance(d, dict):
        ctx = d.get("context", {})
        if "load_avg" in ctx:
            load = ctx["load_avg"]
        for k in ("load1", "load_average_1m", "loadavg_1min"):
            if k in d:
                load = [d[k]]
        runs = d.get("runs")
        if isinstance(runs, list) and runs and "load_avg_1m_before" in runs[0]:
            load = [runs[0]["load_avg_1m_before"]]
    return {"bench": name, "command": "{} (output given as {})".format(BENCHES[name][0], os.path.basename(path)),
            "machine": None, "load_before": load, "load_after": None, "wall_s": None, "output": d}


def load_text(r):
    if not BENCHES[r["bench"]][2]:
        return "model, no timing"
    b, a = r.get("load_before"), r.get("load_after")
    if not b:
        return "load not recorded"
    return "{:.1f} -> {:.1f}".format(b[0], a[0]) if a else "{:.1f}".format(b[0])


def header(r):
    m = r.get("machine") or {}
    where = "{} cores ({}), {} GiB, shared".format(m["cpus"], m["cpu_model"], m.get("memory_gib")) if m else "machine not recorded"
    parts = ["`{}`".format(r["command"])]
    if r.get("wall_s") is not None:
        parts.append("{:.0f} s of wall time".format(r["wall_s"]))
    if BENCHES[r["bench"]][2]:
        b, a = r.get("load_before"), r.get("load_after")
        if b and a:
            parts.append("load average (1/5/15 min) {} before, {} after".format(
                " / ".join("%.2f" % x for x in b), " / ".join("%.2f" % x for x in a)))
        elif b:
            parts.append("load average {:.2f} (the benchmark's own reading)".format(b[0]))
        parts.append(where)
    if r.get("exit_code"):
        parts.append("exit status {}".format(r["exit_code"]))
    return "; ".join(parts) + "."


def table(head, rows):
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def f(v, fmt="{:.1f}"):
    return "-" if v is None else fmt.format(v)


# --- each benchmark: its summary rows (figure, measured, target) and its fuller table ---

def gbench(d):
    # Names without Google Benchmark's options ("BM_X/min_time:2.000" -> "BM_X").
    return {re.sub(r"/min_time:[0-9.]+$", "", b["name"]): b for b in d.get("benchmarks", [])
            if b.get("run_type", "iteration") == "iteration"}


def control_rows(d):
    b = gbench(d)
    ns = lambda n: f(b[n]["cpu_time"], "{:.0f}") if n in b else "-"
    exp = b.get("BM_ExperimentRealTimeFactor", {})
    return ("leader step {} / {} ns (on / improved), follower step {} ns (CPU); experiment {} real time (CPU)".format(
        ns("BM_LeaderStep/1"), ns("BM_LeaderStep/3"), ns("BM_FollowerStep"), f(exp.get("rtf_cpu"), "{:.0f}x")),
        "< 250 ns; > 1000x")


def control_full(d):
    names = {"BM_LeaderStep/1": "leader step, on", "BM_LeaderStep/3": "leader step, improved",
             "BM_FollowerStep": "follower step", "BM_ImpedanceStep": "3-DOF impedance step",
             "BM_ExperimentRealTimeFactor": "in-process experiment (30 s simulated)"}
    rows = []
    for n, b in gbench(d).items():
        extra = ", ".join("{} {:.2f}".format(k, b[k]) for k in ("rtf_cpu", "rtf_wall", "us_per_tick_cpu") if k in b)
        rows.append((names.get(n, n), "{:.1f} {}".format(b["real_time"], b["time_unit"]),
                     "{:.1f} {}".format(b["cpu_time"], b["time_unit"]), b["iterations"], extra or ""))
    return table(["benchmark", "wall", "CPU", "iterations", "counters"], rows)


def planner_rows(d):
    base = d.get("baseline_rrtconnect", {})
    return ("{} jobs: {:.0f} % found, median {:.1f} ms ({:.1f} CPU), p95 {:.1f} ms ({:.1f} CPU), length ratio {}; "
            "OMPL RRTConnect (defaults) {}".format(
                d.get("jobs"), 100 * d["success_rate"], d["median_ms"], d["median_cpu_ms"], d["p95_ms"], d["p95_cpu_ms"],
                f(d.get("length_ratio"), "{:.3f}"), "{:.0f} % found".format(100 * base["success_rate"]) if base else "not run"),
            "100 %, < 50 ms, < 200 ms, <= 1.15")


def planner_full(d):
    rows = []
    for key, label in (("", "ours"), ("baseline_rrtconnect", "OMPL RRTConnect, defaults"),
                       ("rrtconnect_tuned", "OMPL RRTConnect, range 2 m, 0.05 m, shortcut"),
                       ("reference", "reference (fine lattice, exhaustive)")):
        s = d if key == "" else d.get(key)
        if not s:
            continue
        lr = ("{:.3f} / {:.3f}".format(s["length_ratio"], s["length_ratio_p95"]) if "length_ratio" in s
              else ("1" if key == "reference" else "-"))
        rows.append((label, "{:.1%}".format(s["success_rate"]), "{:.1f} ({:.1f})".format(s["median_ms"], s["median_cpu_ms"]),
                     "{:.1f} ({:.1f})".format(s["p95_ms"], s["p95_cpu_ms"]), "{:.0f}".format(s["max_ms"]), lr,
                     "{:.0f}".format(s.get("roadmap_build_ms", 0))))
    text = ("Garage `{}`, {} jobs, occupancy {}:\n\n".format(d.get("garage"), d.get("jobs"), d.get("occupancy")) +
            table(["planner", "success", "median ms (CPU)", "p95 ms (CPU)", "max ms", "length ratio median / p95",
                   "roadmap build ms"], rows))
    busy = d.get("with_reservations")
    if busy:
        rows = []
        for key, label in (("clearance", "round robin, 2 s time clearance"), ("flush", "round robin, no clearance"),
                           ("clearance_in_time_order", "in time order, 2 s time clearance")):
            b = busy.get(key)
            if b:
                rows.append((label, b["planned"], "{:.1%}".format(b["success_rate"]), "%.1f" % b["median_ms"],
                             "%.1f" % b["p95_ms"], "%.0f" % b["mean_wait_s"], b.get("commit_refused", 0),
                             b.get("fragile_within_2s", 0)))
        text += ("\n\nBusy sequence: {} jobs, {} s apart, each planned against the reservations of the other pairs' "
                 "jobs still running ({} pairs):\n\n".format(busy["jobs"], busy["gap_s"], busy["jobs_running_at_once"]) +
                 table(["order and clearance", "planned", "found", "median ms", "p95 ms", "mean wait s",
                        "commit refused", "fragile within 2 s"], rows))
    return text


def api_rows(d):
    return ("{:,.0f} durable submissions/s and {:,.0f} reads/s saturated; p99 {:.2f} ms at 2,000 submissions/s, "
            "{:.2f} ms at 10,000 reads/s".format(d["submit_per_s"], d["read_per_s"], d["submit_p99_ms"], d["read_p99_ms"]),
            ">= 2,000/s; >= 10,000/s; p99 < 20 ms")


def api_full(d):
    rows = [("submit, saturated", "{:,.0f}".format(d["submit_per_s"]), f(d.get("submit_sat_p50_ms"), "{:.2f}"),
             f(d.get("submit_sat_p99_ms"), "{:.2f}"), f(d.get("server_cpu_us_per_submit"), "{:.0f}")),
            ("read, saturated", "{:,.0f}".format(d["read_per_s"]), f(d.get("read_sat_p50_ms"), "{:.2f}"),
             f(d.get("read_sat_p99_ms"), "{:.2f}"), f(d.get("server_cpu_us_per_read"), "{:.0f}")),
            ("submit, paced", "{:,.0f}".format(d["submit_paced_per_s"]), "{:.2f}".format(d["submit_p50_ms"]),
             "{:.2f}".format(d["submit_p99_ms"]), ""),
            ("read, paced", "{:,.0f}".format(d["read_paced_per_s"]), "{:.2f}".format(d["read_p50_ms"]),
             "{:.2f}".format(d["read_p99_ms"]), "")]
    return (table(["phase", "per s", "p50 ms", "p99 ms", "server CPU per request (us)"], rows) +
            "\n\n{} connections, {} s per phase, {} errors, {:,} jobs acknowledged; {}.".format(
                d.get("connections"), d.get("seconds_per_phase"), d.get("errors"), d.get("jobs_acknowledged", 0),
                d.get("durability", "")))


def sim_rows(d):
    return ("lockstep {:.1f}x real time (30 s transport, 2 agents); 1 kHz period error p99 {:.1f} us ({})".format(
        d["lockstep_rtf"], d["rt_period_p99_us"], d.get("rt_period_p99_us_is", "").replace("_", " ")),
        ">= 20x; < 250 us")


def sim_full(d):
    rows = []
    for name, s in d.get("rt_period", {}).items():
        note = "refused: " + s["refused"] if s.get("refused") else ""
        rows.append((name.replace("_", " "), f(s.get("p50_us")), f(s.get("p99_us")), f(s.get("p999_us")),
                     f(s.get("max_us")), note))
    rt = d.get("realtime", {})
    late = ", ".join("{} {:.1f} us".format(k.split("_")[0], v) for k, v in rt.items() if k.endswith("_wake_late_p99_us"))
    rt_text = ("simulator period p50 / p99 / max {} / {} / {} us; agents' wake-up lateness p99: {}; final car y {} m"
               .format(f(rt.get("sim_period_p50_us")), f(rt.get("sim_period_p99_us")), f(rt.get("sim_period_max_us")),
                       late or "-", f(rt.get("final_car_y_m"), "{:.3f}")) if rt else "-")
    return (table(["way of waiting (1 kHz loop)", "p50 us", "p99 us", "p99.9 us", "max us", ""], rows) +
            "\n\nLockstep real-time factor {:.1f}x (median of {}). Real-time mode through the processes: {}.".format(
                d["lockstep_rtf"], ", ".join("%.1f" % x for x in d.get("lockstep_rtf_runs", [])), rt_text))


def transport_rows(d):
    return ("{} of {} stable; estimation error p99 {:.0f} mm; placement p99 {:.0f} mm; internal force max {:.1f} % of the "
            "weight, closest robot to its car {:.1f} cm (unstable runs included)".format(
                round(d["stable_fraction"] * d["runs"]), d["runs"], d["estimation_error_p99_mm"],
                d["placement_error_p99_mm"], 100 * d["max_internal_force_ratio"], 100 * d["min_carried_clearance_m"]),
            "all; 30 mm; -; 3 %, 6 cm")


def margins_min(d):
    gm = pm = dm = float("inf")
    damping = float("inf")
    for p in d["points"]:
        for axis in ("translation", "yaw"):
            r = p[axis]
            damping = min(damping, r["min_damping"])
            for m in r["margins"].values():
                num = lambda v: float("inf") if v is None else v
                gm = min(gm, num(m["gain_margin_db"]), num(m["gain_reduction_margin_db"]))
                pm, dm = min(pm, num(m["phase_margin_deg"])), min(dm, num(m["delay_margin_ms"]))
    return gm, pm, dm, damping


def margins_rows(d):
    gm, pm, dm, _ = margins_min(d)
    return ("smallest over 4 cars: {:.1f} dB, {:.1f} deg, {:.0f} ms; {}".format(
        gm, pm, dm, "all stable" if d.get("all_stable") else "NOT all stable"), "6 dB, 30 deg, 23 ms")


def margins_full(d):
    rows = []
    for p in d["points"]:
        for axis in ("translation", "yaw"):
            r, gm, pm, dm, weak = p[axis], float("inf"), float("inf"), float("inf"), ""
            for name, m in r["margins"].items():
                num = lambda v: float("inf") if v is None else v
                if num(m["phase_margin_deg"]) < pm:
                    pm, weak = num(m["phase_margin_deg"]), name
                gm = min(gm, num(m["gain_margin_db"]), num(m["gain_reduction_margin_db"]))
                dm = min(dm, num(m["delay_margin_ms"]))
            rows.append(("{}, {:,.0f} kg".format(p["car"], p["mass_kg"]), axis, "yes" if r["stable"] else "**no**",
                         "{:.2f}".format(r["min_damping"]), weak.replace("_", " "), "%.1f" % gm, "%.1f" % pm, "%.1f" % dm))
    return ("Compensation {}, gains {}, impedance at the {}, caster lag {} s, link latency {} tick(s):\n\n".format(
        d.get("compensation"), d.get("gains"), d.get("impedance_at"), d.get("caster_lag_s"), d.get("latency_ticks")) +
        table(["car", "axis", "stable", "damping", "weakest at (phase)", "GM [dB]", "PM [deg]", "DM [ms]"], rows))


def garage_rows(d):
    runs = {r["pairs"]: r for r in d.get("runs", []) if "cars_per_hour" in r}
    done = "; ".join("{} pair{}: {:.1f} cars per hour, {} of {} jobs, {} contacts".format(
        n, "" if n == 1 else "s", r["cars_per_hour"], r["jobs_done"], r["jobs_done"] + r["jobs_failed"], r["collisions"])
        for n, r in sorted(runs.items()))
    missing = [str(n) for n in (1, 2, 4, 6) if n not in runs]
    if missing:
        done += ("; " if done else "") + "{} pairs: {}".format(", ".join(missing), NOT_MEASURED)
    return (done + " (simulated time, large garage)", "")


def garage_full(d):
    runs = {r["pairs"]: r for r in d.get("runs", [])}
    rows = []
    for n in sorted(set(runs) | {1, 2, 4, 6}):
        r = runs.get(n)
        if not r or "cars_per_hour" not in r:
            rows.append((n, (r or {}).get("error", NOT_MEASURED)) + ("",) * 8)
            continue
        rows.append((n, "{} / {}".format(r["jobs_done"], r["jobs_failed"]), "%.1f" % r["cars_per_hour"],
                     "%.1f s" % r["mean_job_s"], "%.1f / %.1f s" % (r["retrieve_mean_s"], r["retrieve_p95_s"]),
                     r["collisions"], "%.1f cm" % (100 * r["min_carried_clearance_m"]), "%.0f s" % r["sim_s"],
                     "%.0f s" % r["wall_s"], "%.1f -> %.1f" % (r["load_avg_1m_before"], r["load_avg_1m_after"])))
    return table(["pairs", "jobs done / failed", "cars per hour", "mean job", "retrieve mean / p95", "contacts",
                  "car clearance", "simulated", "wall", "load"], rows)


SECTIONS = [("control", "icart-bench-control", control_rows, control_full),
            ("planner", "icart-bench-planner", planner_rows, planner_full),
            ("api", "icart-bench-api", api_rows, api_full),
            ("sim", "icart-bench-sim", sim_rows, sim_full),
            ("transport", "icart-bench-transport", transport_rows, None),
            ("transport-improved", "icart-bench-transport --compensation improved", transport_rows, None),
            ("margins", "icart-margins", margins_rows, margins_full),
            ("margins-improved", "icart-margins --compensation improved", margins_rows, margins_full),
            ("garage", "icart-bench-garage", garage_rows, garage_full)]


def summary(recs):
    rows = []
    for name, label, row_of, _ in SECTIONS:
        r = recs.get(name)
        measured, target = row_of(r["output"]) if r else (NOT_MEASURED, "")
        rows.append(("`{}`".format(label), measured, target, load_text(r) if r else ""))
    m = next((r["machine"] for r in recs.values() if r.get("machine")), None)
    where = ("Measured on {} cores ({}, {} GiB), shared and noisy".format(m["cpus"], m["cpu_model"], m.get("memory_gib"))
             if m else "The machine was not recorded with these outputs")
    return (table(["benchmark", "measured", "target", "load (1 min, before -> after)"], rows) +
            "\n\n{}: a timing moves with the load beside it.".format(where))


def replace(src, begin, end, text, path):
    if begin not in src or end not in src:
        sys.exit("{}: no {} ... {} markers".format(path, begin, end))
    return re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda _: begin + "\n" + text + "\n" + end, src, flags=re.S)


def write(recs, paths):
    tt = transport_table()
    for path in paths:
        src = open(path).read()
        if "<!-- bench-summary:begin -->" in src:
            src = replace(src, "<!-- bench-summary:begin -->", "<!-- bench-summary:end -->", summary(recs), path)
        for name, _, _, full in SECTIONS:
            r = recs.get(name)
            if name == "transport":
                if tt.BEGIN in src:
                    src = replace(src, tt.BEGIN, tt.END, tt.tables(r["output"]) if r else NOT_MEASURED + ".", path)
                begin, end = "<!-- bench:transport:begin -->", "<!-- bench:transport:end -->"
                if begin in src:
                    src = replace(src, begin, end, header(r) if r else NOT_MEASURED + ".", path)
                continue
            if full is None:
                full = tt.tables
            begin, end = "<!-- bench:{}:begin -->".format(name), "<!-- bench:{}:end -->".format(name)
            if begin in src:
                text = (header(r) + "\n\n" + full(r["output"])) if r else NOT_MEASURED + "."
                src = replace(src, begin, end, text, path)
        open(path, "w").write(src)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="run benchmarks, keep their JSON in --dir")
    r.add_argument("names", nargs="*", default=[], help=" ".join(BENCHES))
    r.add_argument("--bin", default=os.path.join(ROOT, "build", "bin"))
    r.add_argument("--dir", default=os.path.join(ROOT, "out", "bench"))
    w = sub.add_parser("write", help="write the tables")
    w.add_argument("--dir", default=os.path.join(ROOT, "out", "bench"))
    w.add_argument("--json", action="append", default=[], metavar="NAME=FILE")
    w.add_argument("--into", nargs="*", default=[os.path.join(ROOT, "README.md"), os.path.join(ROOT, "docs", "benchmarks.md")])
    argv = sys.argv[1:]
    extra = argv[argv.index("--") + 1:] if "--" in argv else []
    a = ap.parse_args(argv[:argv.index("--")] if "--" in argv else argv)
    if a.cmd == "run":
        names = a.names or QUICK
        unknown = [n for n in names if n not in BENCHES]
        if unknown:
            sys.exit("unknown benchmark {}; one of: {}".format(" ".join(unknown), " ".join(BENCHES)))
        if extra and len(names) != 1:
            sys.exit("options after -- are for one benchmark: name it")
        return run(names, extra, a.bin, a.dir)
    recs = {}
    for name in BENCHES:
        p = os.path.join(a.dir, name + ".json")
        if os.path.exists(p):
            recs[name] = record(name, p)
    for item in a.json:
        name, _, path = item.partition("=")
        if name not in BENCHES or not path:
            sys.exit("--json NAME=FILE, NAME one of: " + " ".join(BENCHES))
        recs[name] = record(name, path)
    write(recs, a.into)
    return 0


if __name__ == "__main__":
    sys.exit(main())
