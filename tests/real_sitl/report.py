"""Checks the real-SITL flights against the issue's limits and writes the markdown report.

Usage: report.py RUN_DIR... --out REPORT.md [--strict]
Each RUN_DIR is what fly.py wrote (summary.json, metrics.json, mission.csv). With --strict the
exit code is 1 when any limit is missed (the CI tier), else the report only states it.
"""

import argparse
import csv
import json
import sys
from pathlib import Path

SS_ERROR_MAX_MM = 5.0
OVERSHOOT_MAX_PCT = 20.0
UNDER_LOWEST_TARGET_MAX_M = 0.010
# The hover after the hand-back: the altitude 10 s later within this of the one at the hand-back.
HOVER_ALT_TOLERANCE_M = 0.3


def check(run: Path):
    s = json.loads((run / "summary.json").read_text())
    m = s.get("metrics") or {}
    sq = m.get("square") or {}
    rows = []
    if (run / "mission.csv").exists():
        with open(run / "mission.csv") as f:
            rows = list(csv.DictReader(f))
    targets = [float(r["target_m"]) for r in rows if r.get("target_m")]
    truths = [float(r["truth_m"]) for r in rows if r.get("truth_m")]
    commanded = [float(r["commanded_distance_m"]) for r in rows if r.get("commanded_distance_m")]
    lowest = min(targets) if targets else None
    results = []

    def limit(name, ok, value):
        results.append((name, bool(ok), value))

    limit("took off", s.get("took_off"), s.get("took_off"))
    limit("distance ingested by the autopilot", s.get("ingested", 0) > 0, s.get("ingested", 0))
    limit("mission exit code 0", s.get("mission_exit") == 0, s.get("mission_exit"))
    ss = sq.get("ss_error_mm")
    limit(f"steady-state error <= {SS_ERROR_MAX_MM} mm", ss is not None and ss <= SS_ERROR_MAX_MM, ss)
    ov = sq.get("overshoot_pct")
    limit(f"overshoot <= {OVERSHOOT_MAX_PCT} %", ov is not None and ov <= OVERSHOOT_MAX_PCT, ov)
    closest = min(truths) if truths else None
    limit("truly never closer than 10 mm under the lowest target",
          closest is not None and lowest is not None and closest >= lowest - UNDER_LOWEST_TARGET_MAX_M,
          closest)
    min_cmd = min(commanded) if commanded else None
    min_allowed = s.get("min_distance_m", 0.08)
    limit("no commanded target inside the minimum distance",
          min_cmd is not None and min_cmd >= min_allowed - 1e-9, min_cmd)
    limit("hand-back: in LOITER / Hold (HEARTBEAT)", s.get("hold_after"), s.get("hold_after"))
    alt, alt0 = s.get("alt_after_m"), s.get("alt_at_hand_back_m")
    limit(f"hand-back: still hovering 10 s later (altitude within {HOVER_ALT_TOLERANCE_M} m)",
          alt is not None and alt0 is not None and abs(alt - alt0) <= HOVER_ALT_TOLERANCE_M
          and alt > 0.5, alt)
    return s, sq, results


def plot(run: Path, flavour: str, out_dir: Path):
    """The flight as a PNG beside the report: target, true and estimated distance, commanded
    distance (None when matplotlib is missing or there is no log)."""
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    if not (run / "mission.csv").exists():
        return None
    with open(run / "mission.csv") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return None

    def col(name):
        return [float(r[name]) * 1000 if r.get(name) else float("nan") for r in rows]

    t = [float(r["time_s"]) for r in rows]
    fig, ax = plt.subplots(figsize=(10, 4))
    ax.plot(t, col("target_m"), "k--", lw=1, label="target")
    ax.plot(t, col("commanded_distance_m"), lw=0.8, alpha=0.6, label="commanded distance")
    ax.plot(t, col("estimate_m"), lw=0.8, label="sensor estimate")
    ax.plot(t, col("truth_m"), lw=1.5, label="true distance (simulator)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance to the wall (mm)")
    ax.set_title(f"{flavour}: sitl-square")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    name = f"real-sitl-{flavour}.png"
    fig.savefig(out_dir / name, dpi=90)
    plt.close(fig)
    return name


def levels(run: Path):
    """Per level (a stretch of constant target) in its steady state (the second half, as the
    metrics take it): mean truth - target and mean truth - sensor reading (the reading the
    controller held: DISTANCE_SENSOR's centimetres), in mm. Says how much of the steady-state
    error is the sensor's own offset from the truth."""
    if not (run / "mission.csv").exists():
        return []
    with open(run / "mission.csv") as f:
        rows = [r for r in csv.DictReader(f) if r.get("mode") == "active" and r.get("truth_m")]
    windows = []
    for r in rows:
        if not windows or windows[-1][0] != r["target_m"]:
            windows.append((r["target_m"], []))
        windows[-1][1].append(r)
    out = []
    for target, w in windows:
        steady = w[len(w) // 2:]
        err = [float(r["truth_m"]) - float(target) for r in steady]
        off = [float(r["truth_m"]) - float(r["estimate_m"]) for r in steady if r.get("estimate_m")]
        if err and off:
            out.append((float(target) * 1e3, sum(err) / len(err) * 1e3, sum(off) / len(off) * 1e3))
    return out


def fmt(v):
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--strict", action="store_true")
    args = ap.parse_args()
    lines = ["# Real autopilot SITL flights", "",
             "Command: `bash scripts/real-sitl.sh --record` (tests/real_sitl/fly.py per "
             "autopilot, then tests/real_sitl/report.py). The mission is "
             "examples/missions/sitl-square.toml; the sensor is `propsonar sitl --sensor-only` "
             "following the SITL's true state; the vehicle takes off under the test's control and "
             "`propsonar mission --no-arm` flies the square through GUIDED / OFFBOARD. PX4 SIH "
             "flies on the simulator's truth as external vision (tests/real_sitl/mocap.py, "
             "EKF2_EV_CTRL 7, GPS off), as an indoor vehicle on motion capture; its mocap.log "
             "says how far EKF2's estimate stayed from that truth.", ""]
    failed = 0
    for run in args.runs:
        if not (run / "summary.json").exists():
            lines += [f"## {run.name}", "", "not run (no summary.json)", ""]
            failed += 1
            continue
        s, sq, results = check(run)
        lines += [f"## {s['flavour']}", "", "| check | measured | ok |", "|---|---|---|"]
        for name, ok, value in results:
            lines.append(f"| {name} | {fmt(value)} | {'yes' if ok else '**no**'} |")
            failed += not ok
        if sq:
            lines += ["", "Square metrics (truth reference): " + ", ".join(
                f"{k} {fmt(v)}" for k, v in sq.items())]
        per_level = levels(run)
        if per_level:
            lines += ["", "Per level, steady state (mm): truth - target / truth - sensor reading: "
                      + ", ".join(f"{t:.0f}: {e:+.1f} / {o:+.1f}" for t, e, o in per_level)]
        png = plot(run, s["flavour"], args.out.parent)
        if png:
            lines += ["", f"![{s['flavour']} flight]({png})"]
        if s.get("load"):
            lines += ["", f"Load average during the flight: {s['load']}"]
        lines.append("")
    args.out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    if args.strict and failed:
        print(f"report: {failed} check(s) failed", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
