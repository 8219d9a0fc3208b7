"""How often the machine itself stops running programs: a hiccup meter (no ROS involved).

One process per CPU, pinned to it and at real-time priority (SCHED_FIFO when the user may set it; plain
priority otherwise, said in the output), sleeps 0.5 ms at a time and records every wake-up that comes more
than --threshold-ms late. At real-time priority no ordinary process can delay it, so what it records is
time in which that CPU (on a virtual machine: that vCPU) was not running at all: host preemption, not our
code. A program on a stalled vCPU stalls with it, even while the other vCPU runs.

Used two ways:
- alone: ``bench/host_jitter.py --seconds 20`` prints one JSON line: frozen fraction of wall time, number
  of hiccups, their p50/p99/max length, and the longest gap between consecutive readings of a plain busy
  loop for comparison;
- by bench/graph.py, which runs the meter beside the realtime walk (``HiccupMeter``) and classifies each
  foot-switch-to-valve latency sample by whether a machine hiccup overlapped it.
"""

import argparse
import bisect
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time

PERIOD_S = 0.0005


def percentile(sorted_values, q):
    """The q-quantile of an ascending list (the element at index q*n, clamped; q = 1 is the maximum)."""
    return sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))]


def quantile_ci(sorted_values, q, z=1.96):
    """Distribution-free ~95 % confidence interval of the q-quantile of an ascending list: the order
    statistics at ranks n q -/+ z sqrt(n q (1 - q)) (normal approximation of the binomial). With 200
    samples the p99's interval runs from the 5th-largest value to the maximum."""
    n = len(sorted_values)
    if not n:
        return None, None
    d = z * math.sqrt(n * q * (1.0 - q))
    lo = min(n - 1, max(0, math.floor(n * q - d)))
    hi = min(n - 1, max(0, math.ceil(n * q + d)))
    return sorted_values[lo], sorted_values[hi]


def meter(out_path, threshold_s, seconds, cpu):
    """The meter's loop (child process): appends [start, end] of each hiccup (CLOCK_MONOTONIC seconds)."""
    os.sched_setaffinity(0, {cpu})
    policy = "SCHED_OTHER"
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
        policy = "SCHED_FIFO"
    except (PermissionError, AttributeError, OSError):
        pass
    stop = []
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    print("ready", flush=True)
    hiccups = []
    t_end = time.monotonic() + seconds if seconds else float("inf")
    start = prev = time.monotonic()
    while not stop and prev < t_end:
        time.sleep(PERIOD_S)
        now = time.monotonic()
        if now - prev - PERIOD_S > threshold_s:
            hiccups.append((prev + PERIOD_S, now))
        prev = now
    with open(out_path + ".tmp", "w") as f:
        json.dump(dict(policy=policy, cpu=cpu, start=start, end=prev, threshold_s=threshold_s, hiccups=hiccups), f)
    os.replace(out_path + ".tmp", out_path)


class HiccupMeter:
    """Runs one meter per CPU in child processes for the duration of a ``with`` block.

    Afterwards ``.per_cpu`` holds each meter's record, ``.hiccups`` the merged [start, end] list."""

    def __init__(self, threshold_ms=0.5):
        self.threshold_ms = threshold_ms
        self.per_cpu = None
        self.hiccups = None

    def __enter__(self):
        # the meters run at real-time priority: each in its own process group, stopped by __exit__ and, if
        # this program dies first, by the group's atexit hook (mike_ros.procgroup)
        sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
        from mike_ros.procgroup import ProcessGroup

        self._group = ProcessGroup(handle_signals=False)
        self._dir = tempfile.TemporaryDirectory()
        self._outs, self._procs = [], []
        for cpu in sorted(os.sched_getaffinity(0)):
            out = os.path.join(self._dir.name, f"hiccups_{cpu}.json")
            self._outs.append(out)
            self._procs.append(self._group.start([sys.executable, os.path.abspath(__file__), "--meter", out,
                                                  "--cpu", str(cpu), "--threshold-ms", str(self.threshold_ms)],
                                                 stdout=subprocess.PIPE, text=True))
        for p in self._procs:  # each meter says when it is measuring (a loaded machine starts them slowly)
            p.stdout.readline()
        return self

    def __exit__(self, *exc):
        from mike_ros.procgroup import stop

        for p in self._procs:  # SIGTERM is the meter's "write your record and stop"
            stop(p, timeouts=(None, 10.0, 5.0))
            p.stdout.close()
        self._group.close()
        if exc[0] is not None:
            self._dir.cleanup()
            return False
        self.per_cpu = []
        for out in self._outs:
            with open(out) as f:
                self.per_cpu.append(json.load(f))
        self.hiccups = _union(self.per_cpu)
        self._starts = [a for a, _b in self.hiccups]
        self._dir.cleanup()
        return False

    def coarser(self, threshold_ms):
        """The record a meter with the larger threshold ``threshold_ms`` would have taken in the same run: the
        hiccups longer than it (a hiccup's length is the wake-up's lateness, the quantity the threshold cuts)."""
        m = HiccupMeter(threshold_ms)
        cut = threshold_ms * 1e-3
        m.per_cpu = [dict(r, threshold_s=cut, hiccups=[h for h in r["hiccups"] if h[1] - h[0] > cut])
                     for r in self.per_cpu]
        m.hiccups = _union(m.per_cpu)
        m._starts = [a for a, _b in m.hiccups]
        return m

    def overlaps(self, t0, t1):
        """True when a hiccup of any CPU overlapped the interval [t0, t1] (CLOCK_MONOTONIC seconds)."""
        i = bisect.bisect_left(self._starts, t1)  # hiccups starting before t1 are [0, i); merged, so sorted ends
        return i > 0 and self.hiccups[i - 1][1] > t0

    def since_last(self, t):
        """Seconds from the end of the last hiccup that ended before ``t`` (inf if none)."""
        i = bisect.bisect_left(self._starts, t)
        return t - self.hiccups[i - 1][1] if i > 0 and self.hiccups[i - 1][1] <= t else float("inf")

    @staticmethod
    def _stats(hiccups, wall):
        lens = sorted(b - a for a, b in hiccups)
        n = len(lens)

        def pct(q):
            return round(percentile(lens, q) * 1e3, 3) if n else 0.0

        return dict(hiccups=n, hiccups_per_s=round(n / wall, 2) if wall else None,
                    frozen_fraction=round(sum(lens) / wall, 4) if wall else None,
                    hiccup_ms_p50=pct(0.5), hiccup_ms_p99=pct(0.99), hiccup_ms_max=pct(1.0))

    def summary(self):
        r0 = self.per_cpu[0]
        wall = r0["end"] - r0["start"]
        # time in which at least one CPU stood still, and in which all of them did
        any_cpu, all_cpu = _union(self.per_cpu), _intersection(self.per_cpu)
        return dict(scheduler=r0["policy"], threshold_ms=r0["threshold_s"] * 1e3, wall_s=round(wall, 2),
                    cpus={str(r["cpu"]): self._stats(r["hiccups"], wall) for r in self.per_cpu},
                    some_cpu_frozen_fraction=round(sum(b - a for a, b in any_cpu) / wall, 4) if wall else None,
                    all_cpus_frozen_fraction=round(sum(b - a for a, b in all_cpu) / wall, 4) if wall else None)


def _union(records):
    out = []
    for a, b in sorted(h for r in records for h in r["hiccups"]):
        if out and a <= out[-1][1]:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return out


def _intersection(records):
    cur = [list(h) for h in records[0]["hiccups"]]
    for r in records[1:]:
        other, nxt, i, j = r["hiccups"], [], 0, 0
        while i < len(cur) and j < len(other):  # both lists are sorted and non-overlapping
            lo, hi = max(cur[i][0], other[j][0]), min(cur[i][1], other[j][1])
            if lo < hi:
                nxt.append([lo, hi])
            if cur[i][1] < other[j][1]:
                i += 1
            else:
                j += 1
        cur = nxt
    return cur


def busy_gaps(seconds):
    """Longest gaps between consecutive clock readings of a busy loop at ordinary priority [ms]."""
    gaps, t_end = [], time.monotonic() + seconds
    last = time.monotonic()
    while last < t_end:
        now = time.monotonic()
        if now - last > 0.001:
            gaps.append(now - last)
        last = now
    gaps.sort()
    return dict(gaps_over_1ms=len(gaps), stalled_fraction=round(sum(gaps) / seconds, 4),
                longest_ms=round(gaps[-1] * 1e3, 1) if gaps else 0.0)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--threshold-ms", type=float, default=0.5)
    ap.add_argument("--meter", metavar="OUT", help=argparse.SUPPRESS)
    ap.add_argument("--cpu", type=int, default=0, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.meter:
        return meter(a.meter, a.threshold_ms * 1e-3, 0, a.cpu)
    print(f"bench/host_jitter.py: {a.seconds:.0f} s of hiccup metering, then {a.seconds:.0f} s of a busy loop ...",
          file=sys.stderr)
    with HiccupMeter(a.threshold_ms) as m:
        time.sleep(a.seconds)
    out = m.summary()
    out["busy_loop"] = busy_gaps(a.seconds)
    print(json.dumps(out))


if __name__ == "__main__":
    main()
