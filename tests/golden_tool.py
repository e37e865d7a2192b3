"""Record, compare across commits, and measure the numeric spread of the golden outputs.

Run from the repository root with the project's interpreter:

- ``python tests/golden_tool.py --record [CASE ...]``: re-record golden files (a deliberate
  change of outputs, in its own commit, with the figures before and after).
- ``python tests/golden_tool.py --against COMMIT [CASE ...]``: run COMMIT's code in a git
  worktree and the current tree on this machine, and compare them bit for bit (wall-clock
  fields aside). The check for a refactor: same machine, same bits.
- ``python tests/golden_tool.py --spread [CASE ...]``: run each case under every variant of
  :data:`NUMERICS` and print, per float quantity, the largest deviation from the plain run.
  The tolerances of ``golden_compare.TOLERANCES`` were chosen from this table.
- ``python tests/golden_tool.py --check [CASE ...]``: the portable comparison, as the test does.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from golden_compare import (
    CASES,
    GOLDEN,
    ROOT,
    Comparison,
    Deviation,
    bit_differences,
    compare,
    produce,
    record,
)

MOST_DIFFERENT = {
    "GLIBC_TUNABLES": "glibc.cpu.hwcaps=-AVX2,-FMA,-AVX",
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4",
    "ATEN_CPU_CAPABILITY": "default",
    "OMP_NUM_THREADS": "1",
}
"""The numerics that differ most from a modern x86-64 default: CI reruns the goldens under it."""

UNCOMPILED = (
    "import dataclasses, flight.schedule as s\n"
    "s.FLOWN_TRAJECTORY = dataclasses.replace(s.FLOWN_TRAJECTORY, compiled=False)\n"
)
"""``sitecustomize`` that flies with the trajectory solver on CasADi's virtual machine."""

NUMERICS: dict[str, tuple[dict[str, str], str]] = {
    "libm without AVX/FMA": ({"GLIBC_TUNABLES": MOST_DIFFERENT["GLIBC_TUNABLES"]}, ""),
    "numpy without AVX2/AVX-512": (
        {"NPY_DISABLE_CPU_FEATURES": MOST_DIFFERENT["NPY_DISABLE_CPU_FEATURES"]}, ""),
    "torch default kernels": ({"ATEN_CPU_CAPABILITY": "default"}, ""),
    "1 thread": ({"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}, ""),
    "2 threads": ({"OMP_NUM_THREADS": "2", "MKL_NUM_THREADS": "2"}, ""),
    "solver uncompiled": ({}, UNCOMPILED),
    "all of the first four": (MOST_DIFFERENT, ""),
}
"""Variant name -> (environment overrides, ``sitecustomize`` source run in every process)."""


def variant_env(overrides: dict[str, str], site: str, folder: Path) -> dict[str, str]:
    """Return the environment of a variant: ``overrides``, and ``site`` as a ``sitecustomize``.

    The module is found through ``PYTHONPATH``, so the fleet's worker processes run it too.
    """
    env = dict(os.environ, **overrides)
    if site:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "sitecustomize.py").write_text(site, encoding="utf-8")
        env["PYTHONPATH"] = os.pathsep.join(p for p in (str(folder), env.get("PYTHONPATH"))
                                            if p)
    return env


def spread(cases: list[str]) -> int:
    """Print each float quantity's largest deviation under each numerics variant."""
    worst: dict[str, tuple[Deviation, str]] = {}
    flips: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for case in cases:
            plain = Path(tmp) / case / "plain"
            produce(case, plain)
            for k, (name, (overrides, site)) in enumerate(NUMERICS.items()):
                out = Path(tmp) / case / f"v{k}"
                produce(case, out, env=variant_env(overrides, site, Path(tmp) / f"site{k}"))
                c = compare(case, plain, out)
                flips += [f"{case} [{name}] {d}" for d in c.discrete]
                for q, d in c.floats.items():
                    key = f"{case} {q}"
                    if key not in worst or d.rel > worst[key][0].rel:
                        worst[key] = (d, name)
                print(f"{case}: {name}: {len(c.discrete)} discrete differences, "
                      f"{sum(1 for d in c.floats.values() if d.abs)} float quantities moved",
                      flush=True)
    print("\n| case quantity | largest abs | largest rel | variant | worst value |")
    print("|---|---|---|---|---|")
    for key, (d, name) in sorted(worst.items()):
        if d.abs or d.rel:
            print(f"| {key} | {d.abs:.3g} | {d.rel:.3g} | {name} | {d.worst} |")
    unmoved = sorted(k for k, (d, _) in worst.items() if not (d.abs or d.rel))
    print(f"\n{len(unmoved)} float quantities moved under no variant.")
    print(f"discrete differences: {len(flips)}")
    for f in flips[:40]:
        print("  " + f)
    return 1 if flips else 0


def against(commit: str, cases: list[str]) -> int:
    """Compare the current tree's outputs with ``commit``'s, bit for bit, on this machine."""
    sha = subprocess.run(["git", "rev-parse", "--verify", f"{commit}^{{commit}}"], cwd=ROOT,
                         capture_output=True, text=True, check=False)
    if sha.returncode != 0:
        print(f"error: {commit!r} is not a commit of this repository", file=sys.stderr)
        return 2
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "worktree", "add", "--detach", str(tree), sha.stdout.strip()],
                       cwd=ROOT, check=True, capture_output=True)
        try:
            for case in cases:
                old, new = Path(tmp) / case / "old", Path(tmp) / case / "new"
                produce(case, old, root=tree)
                produce(case, new)
                diffs = bit_differences(case, old, new)
                failed += bool(diffs)
                print(f"{case}: {'bit-identical' if not diffs else 'DIFFERS'}")
                for d in diffs:
                    print(f"  {d}")
        finally:
            subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT,
                           check=False, capture_output=True)
    return 1 if failed else 0


def check(cases: list[str]) -> int:
    """Compare the current tree with the recorded golden files, portably (as the test does)."""
    bad = 0
    with tempfile.TemporaryDirectory() as tmp:
        for case in cases:
            produce(case, Path(tmp) / case)
            c: Comparison = compare(case, GOLDEN / case, Path(tmp) / case)
            problems = c.problems()
            bad += bool(problems)
            print(f"{case}: {'within tolerance' if not problems else 'DIFFERS'}")
            for p in problems:
                print(f"  {p}")
    return 1 if bad else 0


def main(argv: list[str]) -> int:
    """Parse the command line and run one mode."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--record", action="store_true", help="re-record the golden files")
    mode.add_argument("--against", metavar="COMMIT",
                      help="compare with COMMIT's outputs bit for bit (same machine)")
    mode.add_argument("--spread", action="store_true",
                      help="measure the float spread under different numerics")
    mode.add_argument("--check", action="store_true", help="the portable comparison")
    parser.add_argument("cases", nargs="*", metavar="CASE",
                        help=f"cases to run (default all: {', '.join(CASES)})")
    args = parser.parse_args(argv)
    unknown = sorted(set(args.cases) - set(CASES))
    if unknown:
        parser.error(f"unknown case {unknown[0]!r}; the cases are {', '.join(CASES)}")
    cases = args.cases or list(CASES)
    if args.record:
        record(cases)
        return 0
    if args.against:
        return against(args.against, cases)
    return spread(cases) if args.spread else check(cases)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
