#!/usr/bin/env python3
"""Compares the host run and the QEMU Cortex-M7 run of the recorded-frames fixture.

Both print one line per frame: `frame I wall_m W distance_m D delay_s T quality Q detected B`
(QEMU adds `instructions N`) after a `config ...` header. Fails (exit 1) if the frame sets differ
or any distance differs by more than 1 mm. Prints instructions per frame and the CPU share they
mean on the Teensy 4.0 (600 MHz, at the firmware's default estimate rate), and writes that to
the results file. Also checks the stack peak the QEMU run measured against the Teensy's stack.
Usage: compare_runs.py HOST.txt QEMU.txt [--results docs/results/firmware-cpu.md]
"""
import argparse
import statistics
import sys

TOLERANCE_M = 0.001
CPU_HZ = 600e6
# PSN_RATE_HZ's maximum (propsonar-dialect params): the fastest estimate rate the sensor offers.
MAX_RATE_HZ = 50.0
GOAL_SHARE = 0.25
# The board's main frame holds a little more than the harness's (drivers, USB buffers).
STACK_MARGIN_BYTES = 16 * 1024


def parse(path):
    frames, header, calibration, stack = {}, {}, {}, {}
    for line in open(path):
        words = line.split()
        if not words:
            continue
        kv = dict(zip(words[::2], words[1::2]))
        rest = dict(zip(words[1::2], words[2::2]))
        if words[0] == "frame":
            frames[int(words[1])] = kv
        elif words[0] == "config":
            header = rest
        elif words[0] == "calibration":
            calibration = rest
        elif words[0] == "stack":
            stack = rest
        elif words[0] in ("error:", "panic:"):
            sys.exit(f"{path}: {line.strip()}")
    return header, calibration, stack, frames


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("host")
    ap.add_argument("qemu")
    ap.add_argument("--results")
    args = ap.parse_args()
    h_cfg, _, _, host = parse(args.host)
    q_cfg, q_cal, q_stack, qemu = parse(args.qemu)
    if not q_stack:
        sys.exit("the QEMU run did not report its stack peak (did it finish?)")
    if not host or sorted(host) != sorted(qemu):
        sys.exit(f"frame sets differ: host {len(host)} frames, qemu {len(qemu)} frames")
    if h_cfg != q_cfg:
        sys.exit(f"configs differ: host {h_cfg} vs qemu {q_cfg}")
    worst = 0.0
    print(f"{'frame':>5} {'wall_m':>7} {'host_m':>9} {'qemu_m':>9} {'diff_mm':>8} {'q':>3} {'instructions':>12}")
    for i in sorted(host):
        d_h, d_q = float(host[i]["distance_m"]), float(qemu[i]["distance_m"])
        diff = abs(d_h - d_q)
        worst = max(worst, diff)
        print(f"{i:5d} {float(host[i]['wall_m']):7.3f} {d_h:9.4f} {d_q:9.4f} {diff * 1e3:8.4f} "
              f"{host[i]['quality']:>3} {int(qemu[i]['instructions']):12d}")
    instr = [int(qemu[i]["instructions"]) for i in sorted(qemu)]
    # The first frame also pays one-off work (tracker start); the steady state is the rest.
    steady = instr[1:] if len(instr) > 1 else instr
    mean, peak = statistics.mean(steady), max(instr)
    rate_hz = float(q_cfg["board_rate_hz"])
    share = mean * rate_hz / CPU_HZ
    share_peak = peak * rate_hz / CPU_HZ
    print(f"host vs qemu: {len(host)} frames, worst distance difference {worst * 1e3:.4f} mm "
          f"(limit {TOLERANCE_M * 1e3:.0f} mm)")
    print(f"instructions per frame: mean {mean:.0f} (frames 1..), max {peak} "
          f"(calibration: {q_cal.get('instructions_per_tick', '?')} instructions per SysTick tick)")
    share_max = mean * MAX_RATE_HZ / CPU_HZ
    print(f"CPU share at 600 MHz, {rate_hz:.2f} estimates/s: {share * 100:.1f} % (worst frame "
          f"{share_peak * 100:.1f} %), goal < {GOAL_SHARE * 100:.0f} %; at {MAX_RATE_HZ:.0f} Hz "
          f"(PSN_RATE_HZ max): {share_max * 100:.1f} %")
    if args.results:
        with open(args.results, "w") as f:
            f.write("# Firmware CPU share (Teensy 4.0, 600 MHz)\n\n")
            f.write("Produced by `scripts/checks/50-firmware.sh` (firmware/compare_runs.py) from the "
                    "QEMU mps2-an500 Cortex-M7 run of `firmware/fixtures/frames.bin` with "
                    "`-icount shift=0`.\n\n")
            f.write(f"- estimator: {q_cfg.get('method')} / {q_cfg.get('extraction')}, frame "
                    f"{q_cfg.get('frame_len')} samples, hop {q_cfg.get('hop_len')}\n")
            f.write(f"- default estimate rate on the board: {rate_hz:.2f} Hz "
                    f"(44 116.875 Hz audio clock / hop {q_cfg.get('board_hop_len')})\n")
            f.write(f"- instructions per frame (audio framing + estimator + MAVLink encoding): mean "
                    f"{mean:.0f}, worst {peak} over {len(instr)} frames\n")
            f.write(f"- CPU share at 600 MHz, assuming one instruction per cycle (code in ITCM, "
                    f"data in DTCM: zero wait states): **{share * 100:.1f} %** (worst frame "
                    f"{share_peak * 100:.1f} %); goal < {GOAL_SHARE * 100:.0f} %\n")
            f.write(f"- at the fastest rate offered ({MAX_RATE_HZ:.0f} Hz, PSN_RATE_HZ maximum, "
                    f"overlapping frames): {share_max * 100:.1f} %\n")
            f.write(f"- host vs QEMU distances: worst difference {worst * 1e3:.4f} mm over "
                    f"{len(host)} frames (limit 1 mm)\n")
    peak_stack, limit = int(q_stack["peak_bytes"]), int(q_stack["teensy_limit_bytes"])
    print(f"stack peak (app + estimator rebuild, measured in QEMU): {peak_stack} B of the Teensy's "
          f"{limit} B (margin required {STACK_MARGIN_BYTES} B)")
    if args.results:
        with open(args.results, "a") as f:
            f.write(f"- stack peak measured in QEMU (same app code, incl. an estimator rebuild): "
                    f"{peak_stack} B of {limit} B on the Teensy\n")
    if peak_stack + STACK_MARGIN_BYTES > limit:
        sys.exit(f"stack peak {peak_stack} B + margin exceeds the Teensy stack of {limit} B")
    if share > GOAL_SHARE:
        sys.exit(f"CPU share {share * 100:.1f} % above the {GOAL_SHARE * 100:.0f} % goal")
    if worst > TOLERANCE_M:
        sys.exit(f"QEMU distances differ from the host run by up to {worst * 1e3:.3f} mm (> 1 mm)")


if __name__ == "__main__":
    main()
