"""Prop. 3 (``d_C <= d_N + 8``, paper Eq. 13) by enumeration, per flyable margin.

For an ``lx x ly`` area (default the paper's 20 x 20) and margins 0-3, every viable start state
whose cell is in the area (the paper's ``p_u in E``) is paired with every area cell as goal.
``d_C`` is the fewest moves to *enter* the goal through viable states only (vectorized BFS,
``planner.distances``). Printed per margin: viable states (all, and starting in the area),
pairs, the worst ``d_C - d_N``, how many pairs break the bound (goal not enterable counted as
breaking) and their share, cells that can never be entered, the same figures for the
turn-straight-turn paths of the proof (constrained to viable states), and wall times (d_C
enumeration and path generator apart).
A second table repeats the check with start states over the margin too (``starts="flyable"``).

Run: ``.venv/bin/python benchmarks/prop3_enumeration.py [--lx 20 --ly 20 --margins 0 1 2 3]``
"""

from __future__ import annotations

import argparse

from planner.prop3 import Prop3Result, prop3_enumeration
from planner.search_time import search_time_bounds
from planner.viability import Area


def _fmt(value: int | None) -> str:
    return "-" if value is None else str(value)


def _row(r: Prop3Result, area_starts: bool) -> str:
    never = ", ".join(f"({x},{y})" for x, y in r.never_enterable) or "none"
    tst = (
        f"{100 * r.tst_n_found / r.n_pairs:8.3f}% {_fmt(r.tst_worst_excess):>5} "
        f"{r.tst_n_breaking:>6} {r.tst_seconds:>6.2f}"
        if area_starts
        else ""
    )
    return (
        f"{r.margin:>6} {r.n_viable_states:>7} {r.n_start_states:>7} {r.n_pairs:>9} "
        f"{_fmt(r.worst_excess):>6} {r.n_breaking:>8} {100 * r.share_breaking:>8.4f}% "
        f"{r.n_unreachable_pairs:>8} {tst} {r.seconds:>6.2f}  {never}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--lx", type=int, default=20)
    parser.add_argument("--ly", type=int, default=20)
    parser.add_argument("--margins", type=int, nargs="+", default=[0, 1, 2, 3])
    args = parser.parse_args()

    bounds = search_time_bounds(Area(args.lx, args.ly), 15, 0.5, 0.02)
    print(
        f"Bounds for {args.lx} x {args.ly}, N = 15, eta = 0.5, C = 0.02: "
        f"Eq. 11 = {bounds['lower_bound_steps']} steps, "
        f"Eq. 18 = {float(bounds['upper_bound_steps']):.4e} steps"
    )
    print(f"\nProp. 3 on {args.lx} x {args.ly}, start states in the area (paper's p_u in E)")
    head = (
        f"{'margin':>6} {'viable':>7} {'starts':>7} {'pairs':>9} {'worst':>6} {'breaking':>8} "
        f"{'share':>9} {'unreach':>8}"
    )
    print(
        f"{head} {'tst_found':>9} {'tst_w':>5} {'tst_br':>6} {'tst_s':>6} {'dC_s':>6}"
        "  never-enterable cells"
    )
    for m in args.margins:
        print(_row(prop3_enumeration(Area(args.lx, args.ly, m)), area_starts=True))
    print(
        f"\nProp. 3 on {args.lx} x {args.ly}, start states anywhere in area-plus-margin (d_C only)"
    )
    print(f"{head} {'dC_s':>6}  never-enterable cells")
    for m in args.margins:
        r = prop3_enumeration(Area(args.lx, args.ly, m), starts="flyable", with_paths=False)
        print(_row(r, area_starts=False))
    print(
        "\nworst = max d_C - d_N over enterable pairs; breaking = pairs with d_C > d_N + 8 or"
        " goal never entered; unreach = pairs whose goal cannot be entered;\ntst_found = share"
        " of pairs where a turn-straight-turn path through viable states exists, tst_w / tst_br"
        " = its worst d_E - d_N and pairs over the bound; tst_s, dC_s = seconds for each."
    )


if __name__ == "__main__":
    main()
