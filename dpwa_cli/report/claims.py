"""The paper's findings as one family of testable comparisons of per-seed values (the Claims
section), with Holm's correction for testing them together.

Each comparison "A > B" (or "A ≥ B") is a one-sided Welch t-test over the seeds of the two pairs,
on one of four measures (:data:`MEASURES`): the home world's success at the final evaluation,
ConvLab-1's *complete* (the paper's own measure) and ConvLab-2's success under the external
judges, or, for the curve claims, the mean success over the first 120k frames (the area under
the per-seed learning curve divided by its length). Within each measure the p-values of the
whole family are Holm-adjusted, and the verdicts use the adjusted values at α = 0.05:

* ``>``: **holds** when A is significantly greater; **does not hold** when A is significantly
  smaller (the test in the other direction, Holm-adjusted over its own family); otherwise
  **not significant**;
* ``≥``: **holds** when A's mean is at least B's and A is not significantly smaller; **does not
  hold** when A is significantly smaller; otherwise **not significant**.

A pair without values is "not run"; one with fewer than two seeds is "too few seeds".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path
from typing import Any

from dpwa_cli import json_files
from dpwa_cli.errors import DpwaError, shown
from dpwa_cli.report.intervals import interval_text, prob_improvement, prob_improvement_interval
from dpwa_cli.report.stats import Welch, welch
from dpwa_cli.report.tables import EVAL_FILE, markdown_table
from dpwa_cli.report.worlds import judge_pair

ALPHA = 0.05
HOLDS, FAILS, NOT_SIGNIFICANT = "holds", "does not hold", "not significant"
NOT_RUN, TOO_FEW, NOT_APPLICABLE = "not run", "too few seeds", "—"
CURVE_WINDOW = 120_000  # frames: "during the first 120k frames" (paper §5.2)

#: measure -> its column title; "ours" and the judges' for final claims, "auc" for curve claims
MEASURES = {"ours": "ours (home world, success)", "convlab1": "ConvLab-1 judge (complete)",
            "convlab2": "ConvLab-2 judge (success)", "auc": "ours (mean success, first 120k)"}
JUDGE_MEASURES = ("convlab1", "convlab2")  # the external judges' columns


@dataclass(frozen=True)
class Comparison:
    """One testable comparison: ``a`` ``op`` ``b`` (``op``: ">" or "≥")."""

    a: str
    op: str
    b: str


@dataclass(frozen=True)
class Claim:
    """A finding of the paper, the comparisons that make it up, and what they compare: the
    final evaluation (``curve=False``) or the first 120k frames of the learning curves."""

    text: str
    where: str
    comparisons: tuple[Comparison, ...]
    curve: bool = False


def _c(a: str, op: str, b: str) -> Comparison:
    return Comparison(a, op, b)


def _each(a: Sequence[str], op: str, b: Sequence[str]) -> tuple[Comparison, ...]:
    return tuple(_c(x, op, y) for x in a for y in b)


#: the paper's findings (Li et al. 2020, §5.1–§5.3), in the paper's order, then the one test of our
#: own the family holds: the intervention on the transfer diagnosis (docs/runs.md)
CLAIMS: tuple[Claim, ...] = (
    Claim("DQN: GAN-VAE > GAN-AE > Human", "§5.1, Table 1",
          (_c("dqn-gan-vae", ">", "dqn-gan-ae"), _c("dqn-gan-ae", ">", "dqn-human"))),
    Claim("DQN(GAN-VAE) > WDQN(GAN-VAE)", "§5.1, Table 1", (_c("dqn-gan-vae", ">", "wdqn-gan-vae"),)),
    Claim("WDQN(Human) > DQN(Human)", "§5.1, Table 1", (_c("wdqn-human", ">", "dqn-human"),)),
    Claim("WDQN with a learned reward > WDQN(Human)", "§5.1, Table 1",
          (_c("wdqn-gan-vae", ">", "wdqn-human"), _c("wdqn-gan-ae", ">", "wdqn-human"))),
    Claim("WDQN > WDQN-keep (removing the human pairs helps)", "§5.1, Table 1",
          (_c("wdqn-human", ">", "wdqn-keep-human"), _c("wdqn-gan-ae", ">", "wdqn-keep-gan-ae"))),
    Claim("WDQN > WDQN-keep, the paper code's reading (rule-policy experts)",
          "§5.1, Table 1; docs/paper-code.md §6.4",
          (_c("wdqn-rule-human", ">", "wdqn-keep-rule-human"),
           _c("wdqn-rule-gan-ae", ">", "wdqn-keep-rule-gan-ae"))),
    Claim("PPO(GAN-VAE) ≥ PPO(Human) > GAIL / AIRL", "§5.2, Fig. 3",
          (_c("ppo-gan-vae", "≥", "ppo-human"), _c("ppo-human", ">", "gail-adv"),
           _c("ppo-human", ">", "airl-adv"))),
    Claim("GAIL / AIRL rise faster than PPO during the first 120k frames", "§5.2, Fig. 3",
          _each(("gail-adv", "airl-adv"), ">", ("ppo-gan-vae", "ppo-human")), curve=True),
    Claim("Supervised > GAIL / AIRL (the adversarial signal degrades supervised learning)",
          "§5.2, Fig. 3", _each(("supervised-tf",), ">", ("gail-adv", "airl-adv"))),
    Claim("DQN_new(NoHotel) > DQN(Human) on Hotel goals", "§5.3, Fig. 4",
          (_c("transfer-dqn-gan-vae-nohotel", ">", "transfer-dqn-human"),)),
    Claim("The intervention: DQN_new(NoHotel) with domain-free actions > DQN(Human) on Hotel "
          "goals", "docs/runs.md (not the paper's)",
          (_c("transfer-dqn-gan-vae-nohotel-nodomain", ">", "transfer-dqn-human"),)),
)


@dataclass(frozen=True)
class Result:
    """A tested comparison under one measure: the verdict and, where both pairs have ≥ 2
    seeds, the test and its Holm-adjusted p-values (the claimed direction and the other)."""

    comparison: Comparison
    verdict: str
    test: Welch | None = None
    n_a: int = 0
    n_b: int = 0
    p_holm: float | None = None
    p_holm_less: float | None = None


def _seed_sorted(values: Mapping[Any, Any]) -> list[tuple[Any, float]]:
    def key(s):
        return not str(s).isdigit(), int(s) if str(s).isdigit() else 0, str(s)
    return [(s, float(values[s])) for s in sorted(values, key=key)
            if isinstance(values[s], int | float) and not isinstance(values[s], bool)
            and not math.isnan(values[s])]


def holm(ps: Sequence[float]) -> list[float]:
    """Holm's step-down adjustment of a family of p-values (each ≥ its raw value, ≤ 1, and
    monotone in the raw order)."""
    order = sorted(range(len(ps)), key=lambda i: ps[i])
    out, running = [0.0] * len(ps), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        out[i] = running
    return out


def verdict(test: Welch, op: str, p_holm: float, p_holm_less: float,
            alpha: float = ALPHA) -> str:
    """The verdict of one comparison from its Holm-adjusted p-values (module docstring)."""
    if p_holm_less < alpha:
        return FAILS
    if op == ">":
        return HOLDS if p_holm < alpha else NOT_SIGNIFICANT
    if op == "≥":
        return HOLDS if test.diff >= 0 else NOT_SIGNIFICANT
    raise ValueError(f"claims: unknown comparison {op!r}")


def run_family(claims: Sequence[Claim], values_of, alpha: float = ALPHA) -> list[list[Result]]:
    """Every comparison of ``claims``, each on its claim's per-seed values (``values_of(claim)``:
    pair -> values), the p-values Holm-adjusted over the comparisons that could be tested."""
    tests: dict[tuple[int, int], Welch] = {}
    for i, claim in enumerate(claims):
        values = values_of(claim)
        for j, c in enumerate(claim.comparisons):
            a, b = values.get(c.a), values.get(c.b)
            if a is not None and b is not None and len(a) >= 2 and len(b) >= 2:
                tests[i, j] = welch(a, b)
    keys = list(tests)
    greater = dict(zip(keys, holm([tests[k].p_greater for k in keys]), strict=True))
    less = dict(zip(keys, holm([tests[k].p_less for k in keys]), strict=True))
    out = []
    for i, claim in enumerate(claims):
        values, row = values_of(claim), []
        for j, c in enumerate(claim.comparisons):
            n_a, n_b = len(values.get(c.a) or ()), len(values.get(c.b) or ())
            if (i, j) in tests:
                t = tests[i, j]
                row.append(Result(c, verdict(t, c.op, greater[i, j], less[i, j], alpha), t,
                                  n_a, n_b, greater[i, j], less[i, j]))
            else:
                missing = c.a not in values or c.b not in values
                row.append(Result(c, NOT_RUN if missing else TOO_FEW, None, n_a, n_b))
        out.append(row)
    return out


def check_claims(samples: Mapping[str, Mapping[str, Sequence[float]]],
                 claims: Sequence[Claim] = CLAIMS, alpha: float = ALPHA
                 ) -> dict[str, list[tuple[Claim, list[Result]]]]:
    """column -> every claim it tests with its comparisons' results. "ours": every claim, one
    family (the curve claims on their 120k-frame means); "convlab1" / "convlab2": the final
    claims on that judge's values, one family each."""
    def home(claim: Claim) -> Mapping[str, Sequence[float]]:
        return samples.get("auc" if claim.curve else "ours", {})

    out = {"ours": list(zip(claims, run_family(claims, home, alpha), strict=True))}
    final = [c for c in claims if not c.curve]
    for judge in JUDGE_MEASURES:
        results = run_family(final, lambda _c, j=judge: samples.get(j, {}), alpha)
        out[judge] = list(zip(final, results, strict=True))
    return out


def claim_verdict(results: Sequence[Result]) -> str:
    """A claim holds when all its comparisons hold, fails when any fails, else the first other."""
    verdicts = [r.verdict for r in results]
    if all(v == HOLDS for v in verdicts):
        return HOLDS
    if FAILS in verdicts:
        return FAILS
    return next(v for v in verdicts if v != HOLDS)


# ------------------------------------------------------------------------------ per-seed values
def curve_mean(curve, window: int = CURVE_WINDOW) -> float | None:
    """Mean success over frames [0, window] of one seed's curve (frames, success): the
    trapezoid area divided by ``window``; None when the curve stops before ``window``."""
    rows = [(float(f), float(s)) for f, s in zip(curve["frames"], curve["success"], strict=True)
            if f <= window and s == s]
    if not rows or rows[-1][0] < window or rows[0][0] != 0:
        return None
    area = math.fsum((f1 - f0) * (s0 + s1) / 2 for (f0, s0), (f1, s1) in pairwise(rows))
    return area / window


def seed_values(evals: Mapping[str, Mapping], judges: Mapping[str, Mapping] | None = None,
                curves: Mapping[str, Mapping[int, Any]] | None = None
                ) -> dict[str, dict[str, dict[str, float]]]:
    """pair -> measure -> seed -> value: the eval files' home-world success ("ours"), the
    judges' ConvLab-1 complete and ConvLab-2 success (``judges``: reports/judges.json, agents
    named by their seed folders), and each seed curve's mean success over the first 120k frames
    ("auc"). Judge values are kept for the seeds the pair's eval file lists only. This is what
    ``reports/seeds/<pair>.json`` records, and all the Claims test."""
    out: dict[str, dict[str, dict[str, float]]] = {}

    def put(pair: str, measure: str, seed, v) -> None:
        if isinstance(v, int | float) and not isinstance(v, bool) and not math.isnan(v):
            # rounded as reports/seeds/ stores it, so the Claims re-derive from that file
            out.setdefault(pair, {}).setdefault(measure, {})[str(seed)] = round(float(v), 6)

    for pair, entry in evals.items():
        per_seed = (entry or {}).get("per_seed")
        for seed, m in (per_seed.items() if isinstance(per_seed, Mapping) else ()):
            put(pair, "ours", seed, (m or {}).get("success") if isinstance(m, Mapping) else None)
    evaluated = {pair: {str(k) for k in ((entry or {}).get("per_seed") or {})}
                 for pair, entry in evals.items()}
    for agent, results in (judges or {}).items():
        pair, seed = judge_pair(agent)
        # only the seeds the run evaluated: a judges file may hold another run's seeds
        if seed is not None and str(seed) in evaluated.get(pair, ()):
            for judge, key in (("convlab1", "complete"), ("convlab2", "success")):
                put(pair, judge, seed, ((results or {}).get(judge) or {}).get(key))
    for pair, seeds in (curves or {}).items():
        for seed, curve in seeds.items():
            put(pair, "auc", seed, curve_mean(curve))
    return out


def samples_of(values: Mapping[str, Mapping[str, Mapping[str, float]]]
               ) -> dict[str, dict[str, list[float]]]:
    """measure -> pair -> values in seed order, from :func:`seed_values`' table."""
    out: dict[str, dict[str, list[float]]] = {m: {} for m in MEASURES}
    for pair, measures in values.items():
        for measure, seeds in measures.items():
            out.setdefault(measure, {})[pair] = [v for _, v in _seed_sorted(seeds)]
    return out


# ------------------------------------------------------------------------------------ section
def _sample(values: Sequence[float], summary: tuple[float, float] | None = None) -> str:
    """mean ± std (seeds), population std: the evaluate stage's own ``summary`` where given, so
    the section rounds the very number the tables show (a tie such as 0.8745 can round either
    way when the mean is summed again), else computed from ``values``."""
    if not values:
        return "—"
    if summary is None:
        m = math.fsum(values) / len(values)
        summary = (m, math.sqrt(math.fsum((v - m) ** 2 for v in values) / len(values)))
    return f"{summary[0]:.3f} ± {summary[1]:.3f} ({len(values)})"


def summaries_of(evals: Mapping[str, Mapping]) -> dict[str, tuple[float, float]]:
    """pair -> the eval file's stored (mean, std) of success, where it has both."""
    out = {}
    for pair, entry in evals.items():
        m, s = (((entry or {}).get(k) or {}).get("success") for k in ("mean", "std"))
        if all(isinstance(v, int | float) and not isinstance(v, bool) for v in (m, s)):
            out[pair] = (float(m), float(s))
    return out


def _p(p: float | None) -> str:
    if p is None:
        return "—"
    return "< 0.0001" if p < 1e-4 else f"{p:.4f}"


def improvement_cell(a: Sequence[float], b: Sequence[float]) -> str:
    """P(A > B) over seed pairs and its 95 % interval; "—" without values."""
    point = prob_improvement(a, b)
    if point is None:
        return "—"
    interval = prob_improvement_interval(a, b)
    return f"{point:.2f}" + (f" {interval_text(interval, 2)}" if interval else "")


def _judged(r: Result | None) -> str:
    if r is None:
        return NOT_APPLICABLE
    if r.test is None:
        return r.verdict
    return f"{r.verdict} (p {_p(r.p_holm)}; {r.test.diff:+.3f})"


def claims_section(samples: Mapping[str, Mapping[str, Sequence[float]]],
                   names: Mapping[str, str] | None = None, alpha: float = ALPHA,
                   summaries: Mapping[str, tuple[float, float]] | None = None) -> str:
    """The Claims section of results.md: one row per comparison, the home world's test with
    raw and Holm-adjusted p, and the verdict under each judge. ``summaries``: the final
    evaluations' stored mean and std (:func:`summaries_of`)."""
    names, summaries = names or {}, summaries or {}
    checked = check_claims(samples, alpha=alpha)
    judged = {j: {id(claim): rs for claim, rs in checked[j]} for j in JUDGE_MEASURES}
    header = ["claim (paper)", "comparison", "measure", "A (mean ± std (seeds))",
              "B (mean ± std (seeds))", "A − B", "Welch t (df)", "p (A > B)", "p (Holm)",
              "P(A > B) [95 % CI]", "verdict (ours)", "claim verdict (ours)", MEASURES["convlab1"], MEASURES["convlab2"]]
    rows = []
    for claim, results in checked["ours"]:
        overall = claim_verdict(results)
        measure = "auc" if claim.curve else "ours"
        for i, r in enumerate(results):
            c, t = r.comparison, r.test
            js = [judged[j].get(id(claim)) for j in JUDGE_MEASURES]
            rows.append([f"{claim.text} ({claim.where})" if i == 0 else "",
                         f"{names.get(c.a, c.a)} {c.op} {names.get(c.b, c.b)}",
                         "first 120k frames" if claim.curve else "final",
                         *(_sample(samples.get(measure, {}).get(x, []),
                                   None if claim.curve else summaries.get(x)) for x in (c.a, c.b)),
                         f"{t.diff:+.3f}" if t else "—",
                         (f"{t.t:.2f} ({t.df:.1f})" if math.isfinite(t.t) else
                          f"{t.t} (constant samples)") if t else "—",
                         _p(t.p_greater) if t else "—", _p(r.p_holm),
                         improvement_cell(samples.get(measure, {}).get(c.a, []),
                                          samples.get(measure, {}).get(c.b, [])),
                         f"**{r.verdict}**",
                         overall if i == 0 else "",
                         *(_judged(j[i]) if j is not None else NOT_APPLICABLE for j in js)])
    notes = [f"Each comparison is a one-sided Welch t-test (unequal variances) over seeds, "
             f"α = {alpha}, on per-seed values: the home world's success at the final evaluation "
             f"(`{EVAL_FILE}`), or for the curve claim each seed curve's mean success over the "
             f"first {CURVE_WINDOW // 1000}k frames (trapezoid area / {CURVE_WINDOW // 1000}k). "
             "The p-values are Holm-adjusted over the whole family of comparisons in each "
             "column; the verdicts use the adjusted values. \"A > B\" **holds** when A is "
             "significantly greater, **does not hold** when A is significantly smaller (the "
             "test in the other direction, adjusted over its own family), and is **not "
             "significant** otherwise; \"A ≥ B\" holds when A's mean is at least B's and A is "
             "not significantly smaller. A claim holds when all its comparisons do.",
             "The judge columns test the same comparisons on the external judges' per-seed "
             "values (ConvLab-1's *complete*, the paper's measure, and ConvLab-2's success; "
             "`reports/judges.json`), Holm-adjusted within each judge; \"—\": the curve claim "
             "has no judge measure. Every value tested is in `reports/seeds/`.",
             "std: over seeds (population); the test uses the sample variance (scipy's "
             "`ttest_ind`, unequal variances, one-sided).",
             "P(A > B): the probability of improvement (Agarwal et al. 2021, as rliable defines "
             "it): the share of (seed of A, seed of B) pairs where A's value is higher, ties "
             "counting one half; its 95 % interval is the stratified percentile bootstrap "
             "(each pair's seeds resampled, 10,000 times, seeded: docs/reference.md).",
             f"\"{NOT_RUN}\": a pair has no values; \"{TOO_FEW}\": a pair has fewer than two "
             "seeds."]
    body = markdown_table(header, rows)
    return ("## Claims of the paper, tested\n\n" + body + "\n\n"
            + "\n".join(f"- {n}" for n in notes) + "\n")


def rederive(seeds_dir: Path, names: Mapping[str, str] | None = None) -> str:
    """The Claims section again from ``reports/seeds/`` alone (each pair's per-seed values and
    stored summary): what a reader can re-derive from the committed files. A damaged file is one
    DpwaError naming it and what it should hold."""
    values, summaries = {}, {}
    for path in sorted(Path(seeds_dir).glob("*.json")):
        data = _seed_file(path)
        if (summary := data.pop("summary", None)) is not None:
            summaries[path.stem] = (float(summary["mean"]), float(summary["std"]))
        values[path.stem] = data
    return claims_section(samples_of(values), names, summaries=summaries)


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _seed_file(path: Path) -> dict:
    """One ``reports/seeds/<pair>.json``: measure -> {seed: value}, and an optional summary
    {mean, std}; DpwaError naming ``path`` and the first entry that is not so."""
    data = json_files.read(path, "per-seed values file")
    if not isinstance(data, dict):
        raise DpwaError(f"{path}: expected an object of measure -> {{seed: value}}, got "
                        f"{type(data).__name__}")
    for measure, seeds in data.items():
        if measure == "summary":
            if not (isinstance(seeds, Mapping) and all(_number(seeds.get(k))
                                                       for k in ("mean", "std"))):
                raise DpwaError(f"{path}: summary: expected {{mean: number, std: number}}, got "
                                f"{shown(seeds)}")
            continue
        if not isinstance(seeds, Mapping):
            raise DpwaError(f"{path}: {measure}: expected an object of seed -> value, got "
                            f"{shown(seeds)}")
        for seed, v in seeds.items():
            if not (seed.isdigit() and _number(v)):
                raise DpwaError(f"{path}: {measure}.{seed}: expected a seed number -> a finite "
                                f"number, got {shown(seed)}: {shown(v)}")
    return data
