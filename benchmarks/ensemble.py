"""Ensemble kernel cost: ns per bead per RK4 step per run, runs per minute, bytes per bead.

For B = 1, 4, 8, ..., 128 members of the paper's 1-2-1 run (configs/hex121.toml,
each member with its own friction and striker speed) on 1 and 2 threads it
prints the wall time of ``simulate_many`` per bead, step and run (best of
--repeat), next to the single-run kernel (``simulate`` one after another);
then the same for --paper-width members of the paper's whole 2 ms run (the
first 0.2 ms of the table is the wave's first beads only, with most contacts
open: the whole run costs more per step), then the runs per minute of
--points paper runs of the full duration, both ways, and the bytes per bead
and run the batch's arrays take (working arrays and outputs apart; B = 1
runs the single-run kernel). Usage:

    python benchmarks/ensemble.py [--duration 2e-4] [--repeat 3] [--points 64]
                                  [--paper-width 64] [--clock cpu]

``--clock cpu`` times with this process's CPU time instead of the wall clock:
on a machine shared with other jobs it measures the kernel rather than the
queue for a core (1-thread rows; a 2-thread row then sums both threads' time).

``--member-cost`` prints only the issue's "16-member sweep in one process on one
thread" rows: for Hertz members (configs/hex121.toml) and Thornton members
(configs/hex121-plastic.toml, each with its own striker speed, friction and yield
pressure), with RK4 and with velocity Verlet, --width members of the whole paper run (--member-duration, default 2 ms)
through ``simulate_many`` on one thread against one ``simulate`` of the first member,
as the cost per member / a single run's (batch / B / single) and the marginal cost
per member / a single run's ((batch - single) / (B - 1) / single).

``--batch-of-one`` prints what a single run would cost as a batch of one: the
paper run (configs/hex121.toml, --member-duration) and its Verlet and Thornton
variants through the ensemble kernel with one lane, against ``simulate`` (the
single-run kernel), and the ratio (issue 21: "a single run is a batch of one").
"""

from __future__ import annotations

import argparse
import time

from granchan.ensemble import _Batch, _run_batch
from granchan.model.config import load_config
from granchan.model.geometry import build_packing
from granchan.model.precompress import precompress
from granchan.ensemble import simulate_many
from granchan.simulation import simulate

WIDTHS = (1, 4, 8, 16, 32, 64, 128)


def members(base, count):
    return [base.with_overrides({"contact.friction": 0.05 + 0.2 * k / count,
                                 "striker.velocity": 0.5 + 0.01 * k}) for k in range(count)]


def plastic_members(base, count):
    """Thornton members: their own striker speed, friction and yield pressure."""
    return [base.with_overrides({"contact.friction": 0.05 + 0.2 * k / count,
                                 "striker.velocity": 0.55 + 0.05 * k,
                                 "material.yield_pressure": 3.2e9 * (1 - 0.4 * k / count)})
            for k in range(count)]


def member_cost(label, configs, repeat):
    """The B-member batch on one thread against the single run of its first member."""
    simulate_many(configs[:2])  # compile / load the kernels
    simulate(configs[0])
    single = best_of(repeat, lambda: simulate(configs[0]))
    batch = best_of(repeat, lambda: simulate_many(configs, threads=1))
    width = len(configs)
    print(f"| {label} | {width} | {single:.3f} | {batch:.3f} | {batch / width / single:.3f} | "
          f"{(batch - single) / (width - 1) / single:.3f} |", flush=True)


def batch_of_one(label, config, repeat):
    """One config as a one-lane ensemble batch against ``simulate``, the same run."""
    raw = build_packing(config)
    member = [(0, config, raw, precompress(raw, config))]
    _run_batch(member)  # compile / load the kernels
    simulate(config)
    single = best_of(repeat, lambda: simulate(config))
    lanes = best_of(repeat, lambda: _run_batch(member))
    print(f"| {label} | {single:.3f} | {lanes:.3f} | {lanes / single:.2f} |", flush=True)


CLOCK = {"wall": time.perf_counter, "cpu": time.process_time}
clock = time.perf_counter


def best_of(repeat, work):
    best = float("inf")
    for _ in range(repeat):
        start = clock()
        work()
        best = min(best, clock() - start)
    return best


def batch_bytes(configs):
    """Bytes of a batch's working arrays (state, RK4 scratch, coefficient rows, probe)
    and of its output arrays (samples and saved states)."""
    batch = _Batch(configs, [precompress(build_packing(c), c) for c in configs])
    working = [*batch.state, *(a for f in batch.scratch for a in f), *batch.pair_rows,
               *batch.wall_rows, *batch.probe]
    return sum(a.nbytes for a in working), sum(a.nbytes for a in batch.outputs)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2e-4)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--points", type=int, default=64)
    parser.add_argument("--clock", choices=sorted(CLOCK), default="wall")
    parser.add_argument("--paper-width", type=int, default=64,
                        help="members of the whole-duration paper run row")
    parser.add_argument("--member-cost", action="store_true",
                        help="only the cost per member of a --width batch, Hertz and Thornton")
    parser.add_argument("--width", type=int, default=16, help="members (--member-cost)")
    parser.add_argument("--batch-of-one", action="store_true",
                        help="only a single run through the ensemble kernel (one lane)")
    parser.add_argument("--member-duration", type=float, default=2e-3,
                        help="simulated time of each member (--member-cost) [s]")
    args = parser.parse_args()
    global clock
    clock = CLOCK[args.clock]
    if args.batch_of_one:
        print(f"({args.clock} clock, best of {args.repeat}; seconds per run)")
        print("| run | simulate [s] | batch of one [s] | ratio |")
        print("| --- | --- | --- | --- |")
        duration = [f"solver.duration={args.member_duration}"]
        for label, path, extra in (("RK4, Hertz", "configs/hex121.toml", []),
                                   ("RK4, Thornton", "configs/hex121-plastic.toml", []),
                                   ("Verlet, Hertz", "configs/hex121.toml",
                                    ["solver.integrator=verlet"])):
            batch_of_one(label, load_config(path, overrides=duration + extra), args.repeat)
        return
    if args.member_cost:
        print(f"({args.clock} clock, best of {args.repeat}; seconds per run)")
        print("| members | B | single run [s] | batch, 1 thread [s] | per member / single | "
              "marginal per member / single |")
        print("| --- | --- | --- | --- | --- | --- |")
        duration = [f"solver.duration={args.member_duration}"]
        member_cost("Hertz (hex121)", members(
            load_config("configs/hex121.toml", overrides=duration), args.width), args.repeat)
        member_cost("Thornton (hex121-plastic)", plastic_members(
            load_config("configs/hex121-plastic.toml", overrides=duration), args.width),
            args.repeat)
        verlet = duration + ["solver.integrator=verlet"]
        member_cost("Verlet, Hertz (hex121)", members(
            load_config("configs/hex121.toml", overrides=verlet), args.width), args.repeat)
        member_cost("Verlet, Thornton (hex121-plastic)", plastic_members(
            load_config("configs/hex121-plastic.toml", overrides=verlet), args.width),
            args.repeat)
        return
    base = load_config("configs/hex121.toml", overrides=[f"solver.duration={args.duration}"])
    beads = build_packing(base).size
    steps = int(round(base.solver.duration / base.solver.dt))
    simulate_many(members(base, 2))  # compile / load the kernels
    simulate(base)
    single = best_of(args.repeat, lambda: simulate(base)) / (steps * beads)
    print(f"single-run kernel: {single * 1e9:.1f} ns per bead per step")
    print("| B | threads | ns / bead / step / run | working bytes / bead / run | "
          "output bytes / bead / run |")
    print("| --- | --- | --- | --- | --- |")
    for width in WIDTHS:
        configs = members(base, width)
        working, output = (b / (beads * width) for b in batch_bytes(configs))
        for threads in (1, 2):
            seconds = best_of(args.repeat, lambda: simulate_many(configs, threads=threads))
            print(f"| {width} | {threads} | {seconds / (steps * beads * width) * 1e9:.1f} | "
                  f"{working:.0f} | {output:.0f} |", flush=True)
    paper = load_config("configs/hex121.toml")
    paper_steps = int(round(paper.solver.duration / paper.solver.dt))
    configs = members(paper, args.paper_width)
    for threads in (1, 2):  # the whole 2 ms: the wave crosses every contact
        seconds = best_of(1, lambda: simulate_many(configs, threads=threads))
        print(f"paper run (2 ms), B = {args.paper_width}, {threads} thread(s): "
              f"{seconds / (paper_steps * beads * args.paper_width) * 1e9:.1f} ns / bead / "
              "step / run", flush=True)
    configs = members(paper, args.points)
    alone = best_of(1, lambda: [simulate(c) for c in configs])
    together = best_of(1, lambda: simulate_many(configs))
    print(f"{args.points} paper runs: {60 * args.points / alone:.0f} runs/min one by one, "
          f"{60 * args.points / together:.0f} runs/min through simulate_many")


if __name__ == "__main__":
    main()
