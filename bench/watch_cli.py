#!/usr/bin/env python3
"""What `rlg-sfc watch` costs its user beside `rlg-sfc analyze` of the finished run.

    python3 bench/watch_cli.py [BINARY] [UPDATE_S]

(defaults: target/release/rlg-sfc, a minute of rows an update). Simulates the
paper-like run (19 615 revolutions, 8.06 h) with `rlg-sfc simulate`, analyses
the finished file with `analyze --json` (three times; the least CPU time), and
takes its ΔSFC1 standard error, 2% wider, as the watch's target. Then it
writes the file a chunk of UPDATE_S of rows at a time, each chunk cut inside a
line, while `watch --json --interval-s 0.05 --until dsfc1_ppm_per_h=…` follows
it, waiting for each update before writing the next chunk, so that the watch
sees every chunk as one update. The watch process's own CPU time (user +
system, from the kernel's accounting of the child) is compared with the
analysis's; the wall time is mostly this script's waiting and is not the cost.
"""
import json
import os
import resource
import subprocess
import sys
import tempfile
import time


def cpu_of(args):
    """CPU seconds (user + system) of one child process running `args`, and its stdout."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    out = subprocess.run(args, check=True, capture_output=True, text=True).stdout
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), out


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else "target/release/rlg-sfc"
    update_s = float(sys.argv[2]) if len(sys.argv) > 2 else 60.0
    work = tempfile.mkdtemp(prefix="rlg-sfc-watch-")
    run = os.path.join(work, "run.csv")
    subprocess.run([binary, "simulate", "-o", run], check=True)
    analyse_s = min(cpu_of([binary, "analyze", "--json", run])[0] for _ in range(3))
    # The target: the finished run's own ΔSFC1 standard error (its full
    # analysis, as watch's first update of the whole file), 2% wider.
    whole = subprocess.run(
        [binary, "watch", "--json", "--max-updates", "1", run], capture_output=True, text=True
    ).stdout
    sd = json.loads(whole.splitlines()[0])["estimates"]["dsfc1_ppm_per_h"]["stderr"]
    target = f"dsfc1_ppm_per_h={1.02 * sd!r}"

    data = open(run, "rb").read()
    lines = data.split(b"\n")
    header = [i for i, l in enumerate(lines[:10]) if not l[:1].isdigit()]
    first_row = max(header) + 1
    period_s = float(lines[first_row].split(b",")[1])
    rows_per_update = max(1, round(update_s / period_s))
    ends = [i + 1 for i, b in enumerate(data) if b == 0x0A]

    watched = os.path.join(work, "watched.csv")
    open(watched, "wb").close()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    child = subprocess.Popen(
        [binary, "watch", "--json", "--interval-s", "0.05", "--until", target, watched],
        stdout=subprocess.PIPE,
        text=True,
    )
    sent, k, updates, kinds, done = 0, first_row + rows_per_update, 0, {}, None
    with open(watched, "ab") as f:
        while sent < len(data) and not done:
            # Up to 3 bytes into the line after the k-th row: a partial line held back.
            cut = min(ends[k - 1] + 3, len(data)) if k - 1 < len(ends) else len(data)
            f.write(data[sent:cut])
            f.flush()
            sent = cut
            k += rows_per_update
            while True:
                u = json.loads(child.stdout.readline())
                if "revolutions" in u:
                    break
            updates += 1
            kinds[u["analysis"]] = kinds.get(u["analysis"], 0) + 1
            if u["done"]:
                done = (updates, round(u["duration_s"] / 3600, 3))
    if not done:
        child.kill()
    child.wait()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    watch_s = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    print(f"run: {len(ends) - first_row} revolutions, an update every {update_s} s ({rows_per_update} rows)")
    print(f"target {target} met at update and hour {done}; updates by kind {kinds}")
    print(f"rlg-sfc analyze --json of the finished run  {analyse_s:7.3f} s CPU")
    print(f"rlg-sfc watch to the stop                   {watch_s:7.3f} s CPU  ({watch_s / analyse_s:.1f}× the analysis)")



if __name__ == "__main__":
    main()
