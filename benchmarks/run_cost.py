"""What a run cost per t_unit, stretch by stretch, from its progress lines.

    hybrid run SCENE --out RUN_DIR > LOG 2>&1
    python benchmarks/run_cost.py LOG [--bins 0,10,50,100,150,200,300,500,1000]

``hybrid run`` prints a progress line about once a minute: "NAME: t = T of ... t_unit, S
steps, ... wall; R s per t_unit lately, ...", R being the wall time since the line before
over the t_unit since then (perf_counter, three significant digits). The wall time up to
each line is the sum of R dt over the lines before it; at a bin edge it is interpolated
linearly between the two lines around it (so a bin narrower than a minute of wall time is
not resolved); the run's closing line ("t = T t_unit in S steps, W s wall") is the last
point. Prints, per bin, the wall seconds per t_unit and the steps per t_unit, and
the sum of the wall times the lines account for (from the first output at t = 0; the
relaxation before it is not included) with the final line's total, if the log has it.
"""
from __future__ import annotations

import argparse
import re
import sys

import numpy as np

PROGRESS = re.compile(r": t = (?P<t>[-+0-9.eE]+) of [-+0-9.eE]+ t_unit, (?P<steps>\d+) steps, "
                      r".* wall; (?P<rate>[-+0-9.eE]+) s per t_unit lately")
FINAL = re.compile(r": t = (?P<t>[-+0-9.eE]+) t_unit in (?P<steps>\d+) steps, "
                   r"(?P<wall>[-+0-9.eE]+) s wall")


def read_progress(lines):
    """(t, steps, cumulative wall s) at t = 0 and after each progress line; the final
    line's (t, steps, wall) or None."""
    t, steps, wall = [0.0], [0], [0.0]
    final = None
    for line in lines:
        m = PROGRESS.search(line)
        if m:
            tk = float(m["t"])
            wall.append(wall[-1] + float(m["rate"]) * (tk - t[-1]))
            t.append(tk)
            steps.append(int(m["steps"]))
            continue
        m = FINAL.search(line)
        if m:
            final = (float(m["t"]), int(m["steps"]), float(m["wall"]))
    return np.array(t), np.array(steps, float), np.array(wall), final


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("log")
    ap.add_argument("--bins", default="0,10,50,100,150,200,300,500,1000")
    a = ap.parse_args()
    with open(a.log) as f:
        t, steps, wall, final = read_progress(f)
    if final is not None and final[0] > t[-1]:
        # the run's closing line: its wall time is on the same clock as the progress lines'
        t, steps, wall = (np.append(t, final[0]), np.append(steps, final[1]),
                          np.append(wall, final[2]))
    if t.size < 2:
        sys.exit(f"error: {a.log}: no progress lines of hybrid run")
    bins = [float(x) for x in a.bins.split(",")]
    head = "| t | " + " | ".join(f"{lo:g}-{hi:g}" for lo, hi in zip(bins[:-1], bins[1:]))
    cost, count = [], []
    for lo, hi in zip(bins[:-1], bins[1:]):
        if hi > t[-1]:
            cost.append("")
            count.append("")
            continue
        w = np.interp([lo, hi], t, wall)
        s = np.interp([lo, hi], t, steps)
        cost.append(f"{(w[1] - w[0]) / (hi - lo):.3g}")
        count.append(f"{(s[1] - s[0]) / (hi - lo):.3g}")
    print(head + " |")
    print("|---|" + "---|" * (len(bins) - 1))
    print("| s per t_unit | " + " | ".join(cost) + " |")
    print("| steps per t_unit | " + " | ".join(count) + " |")
    print(f"\nthe progress lines account for {wall[-1]:.0f} s to t = {t[-1]:g} "
          f"({int(steps[-1])} steps)", end="")
    print(f"; the run's own total: {final[2]:.0f} s to t = {final[0]:g} ({final[1]} steps)"
          if final else "")


if __name__ == "__main__":
    main()
