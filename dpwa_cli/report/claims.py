"""The paper's findings as testable comparisons of per-seed success rates (the Claims section).

Each comparison "A > B" (or "A ≥ B") is tested with a one-sided Welch t-test over the seeds of
the two pairs' final evaluations (``per_seed[<seed>]["success"]`` of ``metrics/eval/<pair>.json``,
the home world), at α = 0.05:

* ``>``: **holds** when A is significantly greater (p of H1 A > B below α); **does not hold**
  when A is significantly smaller (p of H1 A < B below α); otherwise **not significant**;
* ``≥``: **holds** when A's mean is at least B's; **does not hold** when A is significantly
  smaller; otherwise (A lower, not significantly) **not significant**.

A pair without an evaluation file is "not run"; one with fewer than two seeds is "too few seeds".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from dpwa_cli.report.stats import Welch, welch
from dpwa_cli.report.tables import EVAL_FILE, markdown_table

ALPHA = 0.05
HOLDS, FAILS, NOT_SIGNIFICANT = "holds", "does not hold", "not significant"
NOT_RUN, TOO_FEW = "not run", "too few seeds"


@dataclass(frozen=True)
class Comparison:
    """One testable comparison: ``a`` ``op`` ``b`` on per-seed success (``op``: ">" or "≥")."""

    a: str
    op: str
    b: str


@dataclass(frozen=True)
class Claim:
    """A finding of the paper and the comparisons that make it up."""

    text: str
    where: str
    comparisons: tuple[Comparison, ...]


def _c(a: str, op: str, b: str) -> Comparison:
    return Comparison(a, op, b)


#: the paper's findings (Li et al. 2020, §5.1–§5.3), in the paper's order
CLAIMS: tuple[Claim, ...] = (
    Claim("DQN: GAN-VAE > GAN-AE > Human", "§5.1, Table 1",
          (_c("dqn-gan-vae", ">", "dqn-gan-ae"), _c("dqn-gan-ae", ">", "dqn-human"))),
    Claim("WDQN with a learned reward > WDQN(Human)", "§5.1, Table 1",
          (_c("wdqn-gan-vae", ">", "wdqn-human"), _c("wdqn-gan-ae", ">", "wdqn-human"))),
    Claim("WDQN > WDQN-keep (removing the human pairs helps)", "§5.1, Table 1",
          (_c("wdqn-human", ">", "wdqn-keep-human"), _c("wdqn-gan-ae", ">", "wdqn-keep-gan-ae"))),
    Claim("PPO(GAN-VAE) ≥ PPO(Human) > GAIL / AIRL", "§5.2, Fig. 3",
          (_c("ppo-gan-vae", "≥", "ppo-human"), _c("ppo-human", ">", "gail-adv"),
           _c("ppo-human", ">", "airl-adv"))),
    Claim("DQN_new(NoHotel) > DQN(Human) on Hotel goals", "§5.3, Fig. 4",
          (_c("transfer-dqn-gan-vae-nohotel", ">", "transfer-dqn-human"),)),
)


@dataclass(frozen=True)
class Result:
    """A tested comparison: the verdict and, where both pairs have ≥ 2 seeds, the test."""

    comparison: Comparison
    verdict: str
    test: Welch | None = None
    n_a: int = 0
    n_b: int = 0


def per_seed_values(entry: Mapping[str, Any] | None, key: str = "success") -> list[float]:
    """The seeds' values of ``key`` in seed order (numeric seeds first); nulls left out."""
    if entry is None:
        return []
    per_seed = entry.get("per_seed")
    if not isinstance(per_seed, Mapping):
        return []
    out = []
    for seed in sorted(per_seed, key=lambda s: (not str(s).isdigit(), int(s) if str(s).isdigit()
                                               else 0, str(s))):
        v = (per_seed[seed] or {}).get(key) if isinstance(per_seed[seed], Mapping) else None
        if isinstance(v, int | float) and not isinstance(v, bool) and not math.isnan(v):
            out.append(float(v))
    return out


def verdict(test: Welch, op: str, alpha: float = ALPHA) -> str:
    """The verdict of one comparison from its Welch test (module docstring)."""
    if test.p_less < alpha:
        return FAILS
    if op == ">":
        return HOLDS if test.p_greater < alpha else NOT_SIGNIFICANT
    if op == "≥":
        return HOLDS if test.diff >= 0 else NOT_SIGNIFICANT
    raise ValueError(f"claims: unknown comparison {op!r}")


def check_comparison(cmp: Comparison, evals: Mapping[str, Mapping],
                    alpha: float = ALPHA) -> Result:
    a = per_seed_values(evals.get(cmp.a))
    b = per_seed_values(evals.get(cmp.b))
    if cmp.a not in evals or cmp.b not in evals:
        return Result(cmp, NOT_RUN, None, len(a), len(b))
    if len(a) < 2 or len(b) < 2:
        return Result(cmp, TOO_FEW, None, len(a), len(b))
    test = welch(a, b)
    return Result(cmp, verdict(test, cmp.op, alpha), test, len(a), len(b))


def check_claims(evals: Mapping[str, Mapping], claims: Sequence[Claim] = CLAIMS,
                alpha: float = ALPHA) -> list[tuple[Claim, list[Result]]]:
    """Every claim with the results of its comparisons."""
    return [(claim, [check_comparison(c, evals, alpha) for c in claim.comparisons])
            for claim in claims]


def claim_verdict(results: Sequence[Result]) -> str:
    """A claim holds when all its comparisons hold, fails when any fails, else the first other."""
    verdicts = [r.verdict for r in results]
    if all(v == HOLDS for v in verdicts):
        return HOLDS
    if FAILS in verdicts:
        return FAILS
    return next(v for v in verdicts if v != HOLDS)


# ------------------------------------------------------------------------------------ section
def _sample(values: Sequence[float], entry: Mapping[str, Any] | None = None) -> str:
    """mean ± std (seeds): the evaluate stage's own summary where the entry has one, so the
    section rounds the very number the tables show (a tie such as 0.8745 can round either way
    when the mean is summed again), else computed from ``values``."""
    if not values:
        return "—"
    m, s = (((entry or {}).get(k) or {}).get("success") for k in ("mean", "std"))
    if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in (m, s)):
        m = math.fsum(values) / len(values)
        s = math.sqrt(math.fsum((v - m) ** 2 for v in values) / len(values))
    return f"{m:.3f} ± {s:.3f} ({len(values)})"


def _p(p: float) -> str:
    return "< 0.0001" if p < 1e-4 else f"{p:.4f}"


def claims_section(evals: Mapping[str, Mapping], names: Mapping[str, str] | None = None,
                   alpha: float = ALPHA) -> str:
    """The Claims section of results.md: one row per comparison, with the claim's verdict."""
    names = names or {}
    header = ["claim (paper)", "comparison", "A: success (mean ± std (seeds))",
              "B: success (mean ± std (seeds))", "A − B", "Welch t (df)",
              "one-sided p (A > B)", "verdict", "claim verdict"]
    rows = []
    for claim, results in check_claims(evals, alpha=alpha):
        overall = claim_verdict(results)
        for i, r in enumerate(results):
            c = r.comparison
            a, b = per_seed_values(evals.get(c.a)), per_seed_values(evals.get(c.b))
            t = r.test
            rows.append([f"{claim.text} ({claim.where})" if i == 0 else "",
                         f"{names.get(c.a, c.a)} {c.op} {names.get(c.b, c.b)}",
                         _sample(a, evals.get(c.a)), _sample(b, evals.get(c.b)),
                         f"{t.diff:+.3f}" if t else "—",
                         (f"{t.t:.2f} ({t.df:.1f})" if math.isfinite(t.t) else
                          f"{t.t} (constant samples)") if t else "—",
                         _p(t.p_greater) if t else "—", f"**{r.verdict}**",
                         overall if i == 0 else ""])
    notes = [f"Each comparison is a one-sided Welch t-test (unequal variances) on the per-seed "
             f"success rates of the final evaluation (`{EVAL_FILE}`, home world), "
             f"α = {alpha}. \"A > B\" **holds** when A is significantly greater, **does not "
             "hold** when A is significantly smaller (the test in the other direction), and is "
             "**not significant** otherwise; \"A ≥ B\" holds when A's mean is at least B's and "
             "does not hold when A is significantly smaller. A claim holds when all its "
             "comparisons do.",
             "std: over seeds (population); the test uses the sample variance. The t "
             "distribution is computed by the report itself (regularized incomplete beta), so the "
             "report does not depend on scipy.",
             f"\"{NOT_RUN}\": a pair has no evaluation file; \"{TOO_FEW}\": a pair has fewer "
             "than two evaluated seeds."]
    body = markdown_table(header, rows)
    return ("## Claims of the paper, tested\n\n" + body + "\n\n"
            + "\n".join(f"- {n}" for n in notes) + "\n")
