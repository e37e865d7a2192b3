"""The paper's claims (Sec. 8) checked on an experiment's runs, each with a verdict per rule.

Each check returns, per tie-break rule, whether each comparison holds and the numbers behind
it; comparisons use Welch's t statistic over seeds (:func:`bridge.studies.stats.welch_t`),
censored runs counted as ``n_eval + 1`` steps. The rule of each verdict is written in the
report next to it.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence

import numpy as np

from bridge.studies.paper_runs import PaperRuns, path_kind, path_steps, steps_of
from bridge.studies.stats import stat, welch_t


def _fmt_t(t: float) -> str:
    return "n/a" if math.isnan(t) else f"{t:.1f}"


def _verdict(ok: Sequence[bool]) -> str:
    if not ok:
        return "**not tested** (no runs the rule applies to)"
    if all(ok):
        return "**holds**"
    if any(ok):
        return "**holds in part**"
    return "**does not hold**"


Claim = tuple[list[bool], str]
"""Per rule: the checks of one claim (True = holds) and the numbers behind them."""


def _mean(values: Sequence[float]) -> float:
    return float(np.mean(values)) if len(values) else math.nan


def _claim_98(rep: PaperRuns, rule: str) -> Claim:
    """Claim 1: 98 % in under 200 steps, every cooperative variant at the longest training."""
    longest = rep.lengths[rule][-1]
    lines, ok = [], []
    for lb in rep.labels:
        if lb == "greedy":
            continue
        group = rep.group(lb, longest, rule)
        if not group:
            continue
        s = stat(r.steps_to[98] for r in group)
        worst = max(steps_of(group, 98, penalise=True), default=math.nan)
        ok.append(s.reached == s.total and s.total > 0 and s.mean < 200)
        lines.append(f"{lb} {s.text()} (slowest {worst:.0f})")
    g = stat(r.steps_to[98] for r in rep.group("greedy", rule=rule))
    return ok, f"n_train {longest}: " + "; ".join(lines) + f"; greedy {g.text()}"


def _claim_greedy(rep: PaperRuns, rule: str) -> Claim:
    """Claim 2: greedy much worse (>= 10 % more steps to 98 %, Welch t > 2) than each mode."""
    longest = rep.lengths[rule][-1]
    greedy = steps_of(rep.group("greedy", rule=rule), 98, penalise=True)
    gm = _mean(greedy)
    lines, ok = [], []
    for lb in rep.labels:
        c = steps_of(rep.group(lb, longest, rule), 98, penalise=True)
        if lb == "greedy" or not c:
            continue
        cm = _mean(c)
        t = welch_t(greedy, c)
        rel = (gm - cm) / cm if cm else math.nan
        ok.append(bool(rel >= 0.10 and t > 2))
        lines.append(f"{lb} {cm:.1f} (greedy {100 * rel:+.0f} %, t = {_fmt_t(t)})")
    return ok, f"greedy {gm:.1f} steps vs " + "; ".join(lines)


def _claim_ocl(rep: PaperRuns, rule: str) -> Claim:
    """Claim 3: OCL within 5 % of CL's steps to 98 % at n_train >= 50."""
    ocls = [lb for lb in rep.labels if lb.startswith("OCL") and not lb.endswith("π=0")]
    lines, ok = [], []
    faster = True
    for n_train in rep.lengths[rule]:
        cl = steps_of(rep.group("CL", n_train, rule), 98, penalise=True)
        present = [lb for lb in ocls if rep.group(lb, n_train, rule)]
        if not cl or not present:
            continue
        clm = _mean(cl)
        parts = []
        for lb in present:
            om = _mean(steps_of(rep.group(lb, n_train, rule), 98, penalise=True))
            rel = (om - clm) / clm if clm else math.nan
            if n_train >= 50:
                ok.append(bool(abs(rel) <= 0.05))
            faster = faster and om < clm
            parts.append(f"{lb} {om:.1f} ({100 * rel:+.1f} %)")
        lines.append(f"n_train {n_train}: CL {clm:.1f}, " + ", ".join(parts))
    text = "; ".join(lines)
    if lines and faster:
        text += (
            " — every OCL variant is faster than CL at every training length, so the "
            "premise (CL best, OCL catching up with training) does not hold"
        )
    return ok, text


def _claim_dl(rep: PaperRuns, rule: str) -> Claim:
    """Claim 4: DL slower than CL and OCL π=0.5 (Welch t > 2) at every training length."""
    ocls = [lb for lb in rep.labels if lb.startswith("OCL")]
    ref = "OCL π=0.5" if "OCL π=0.5" in ocls else (ocls[0] if ocls else None)
    lines, ok = [], []
    for n_train in rep.lengths[rule]:
        dl = steps_of(rep.group("DL", n_train, rule), 98, penalise=True)
        cl = steps_of(rep.group("CL", n_train, rule), 98, penalise=True)
        if not dl or not cl:
            continue
        t_cl = welch_t(dl, cl)
        part = f"n_train {n_train}: DL {_mean(dl):.1f} vs CL {_mean(cl):.1f} (t = {_fmt_t(t_cl)})"
        good = t_cl > 2
        o = [] if ref is None else steps_of(rep.group(ref, n_train, rule), 98, penalise=True)
        if o:
            t_o = welch_t(dl, o)
            part += f", {ref} {_mean(o):.1f} (t = {_fmt_t(t_o)})"
            good = good and t_o > 2
        ok.append(bool(good))
        lines.append(part)
    return ok, "; ".join(lines)


def _claim_overlap(rep: PaperRuns, rule: str) -> Claim:
    """Claim 5: greedy path runs repeat more scans than the cooperative ones (Welch t > 2)."""
    curves = {k: v for (r, k), v in rep.overlap_curves().items() if r == rule}
    steps = path_steps(rep)
    lines, ok = [], []
    for gk in (k for k in curves if "greedy" in k):
        gv = curves[gk][:, min(steps, curves[gk].shape[1] - 1)]
        for other in (k for k in curves if "greedy" not in k):
            ov = curves[other][:, min(steps, curves[other].shape[1] - 1)]
            t = welch_t(gv, ov)
            ok.append(bool(t > 2))
            lines.append(
                f"{gk} {100 * gv.mean():.1f} ± {100 * gv.std(ddof=1):.1f} % vs {other} "
                f"{100 * ov.mean():.1f} ± {100 * ov.std(ddof=1):.1f} % (t = {_fmt_t(t)})"
            )
    packs = defaultdict(list)
    for r in rep.paths:
        if r.tie_break == rule and r.packed_share is not None:
            packs[path_kind(r)].append(r.packed_share)
    if packs:
        lines.append(
            "over the whole evaluation, predictions made in packs (UAVs sharing cell and heading, "
            "i.e. following one another): "
            + ", ".join(f"{k} {pct(_mean(v))}" for k, v in sorted(packs.items()))
        )
    return ok, "; ".join(lines)


CLAIMS = (
    (
        "Cooperative search reaches 98 % certainty in under 200 steps",
        "every cooperative variant at the longest training, all runs, mean < 200",
        _claim_98,
    ),
    (
        "Greedy performs much worse than the cooperative modes",
        "greedy's mean steps to 98 % at least 10 % above each cooperative variant's, Welch t > 2",
        _claim_greedy,
    ),
    (
        "OCL (π > 0) is close to CL after about 50 training steps",
        "mean steps to 98 % within 5 % of CL's at n_train >= 50",
        _claim_ocl,
    ),
    (
        "DL is consistently worse than both CL and OCL",
        "DL's steps to 98 % above CL's and OCL π=0.5's with Welch t > 2 at every length",
        _claim_dl,
    ),
)


def verdicts(rep: PaperRuns) -> list[str]:
    """Check the claims of Sec. 8 as markdown items, each with a verdict per tie-break rule."""
    rules = [r for r in rep.rules if rep.lengths[r]]
    if not rules:
        return ["No learned runs in this experiment: nothing to check."]
    out: list[str] = []
    claims: list[tuple[str, str, dict[str, Claim]]] = [
        (title, rule_text, {r: check(rep, r) for r in rules}) for title, rule_text, check in CLAIMS
    ]
    path_rules = [r for r in rep.rules if any(p.tie_break == r for p in rep.paths)]
    if path_rules:
        n_paths = rep.paths[0].n_vehicles
        claims.append(
            (
                "Greedy paths overlap more (they follow each other)",
                f"share of scans on already-scanned cells over the first {path_steps(rep)} "
                f"steps, {n_paths} UAVs, Welch t > 2",
                {r: _claim_overlap(rep, r) for r in path_rules},
            )
        )
    for i, (title, rule_text, per_rule) in enumerate(claims, start=1):
        head = "; ".join(f"{r}: {_verdict(ok)}" for r, (ok, _) in per_rule.items())
        body = [
            f"   - tie-break {r}: {text or 'no runs to compare'}."
            for r, (_, text) in per_rule.items()
        ]
        out.append(f"{i}. *{title}* — {head} (rule: {rule_text}).\n" + "\n".join(body))
    for rule in rules:
        longest = rep.lengths[rule][-1]
        groups = {lb: rep.group(lb, longest, rule) for lb in rep.labels}
        groups = {lb: g for lb, g in groups.items() if g}
        overlap = {lb: stat(r.overlap_50 for r in g) for lb, g in groups.items()}
        packs = {lb: stat(r.packed_share for r in g) for lb, g in groups.items()}
        out.append(
            f"Overlap in the {rep.team}-UAV runs, tie-break {rule}, n_train {longest} (share of "
            "repeat scans until 50 % certainty): "
            + "; ".join(
                f"{lb} {100 * s.mean:.1f} ± {100 * s.std:.1f} %" for lb, s in overlap.items()
            )
            + ". Share of predictions made by UAVs in packs (sharing cell and heading with "
            "another, i.e. following it): "
            + "; ".join(f"{lb} {pct(s.mean)}" for lb, s in packs.items())
            + "."
        )
    return out



def pct(value: float) -> str:
    """Render a share as a whole percentage ("n/a" for nan)."""
    return "n/a" if math.isnan(value) else f"{100 * value:.0f} %"


def _mae_cell(value: float) -> str:
    return "n/a" if math.isnan(value) else f"{value:.3f}"
