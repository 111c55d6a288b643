"""The Claims section: Welch's t-test (scipy) against reference values and against the
hand-written incomplete beta it replaced (``tests/fixtures/welch_before.json``), the verdicts on
hand-made per-seed success rates, and the probability of improvement beside each test."""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

from dpwa_cli.report import claims, stats
from dpwa_cli.report.claims import FAILS, HOLDS, NOT_RUN, NOT_SIGNIFICANT, TOO_FEW, Comparison

BEFORE = json.loads((Path(__file__).parent / "fixtures" / "welch_before.json").read_text())


def test_welch_p_values_agree_with_the_hand_written_ones():
    """scipy's one-sided Welch p-values are the hand-written incomplete beta's to 1e-6, so no
    verdict moves (205 samples of 2-8 seeds, p down to 1e-10)."""
    assert len(BEFORE["cases"]) > 200
    for case in BEFORE["cases"]:
        w = stats.welch(case["a"], case["b"])
        assert abs(w.p_greater - case["p_greater"]) < 1e-6, case
        assert abs(w.p_less - case["p_less"]) < 1e-6, case
        assert w.t == pytest.approx(case["t"], rel=1e-9) and w.df == pytest.approx(case["df"],
                                                                                   rel=1e-9)


def test_welch_matches_reference():
    a = [0.91, 0.88, 0.93, 0.90, 0.87, 0.92, 0.95, 0.89]
    b = [0.85, 0.86, 0.80, 0.91, 0.84, 0.83, 0.88, 0.82]
    w = stats.welch(a, b)  # scipy: t 3.7067856345167485, df 13.115184073313316, p 0.0012995...
    assert w.t == pytest.approx(3.7067856345167485, rel=1e-12)
    assert w.df == pytest.approx(13.115184073313316, rel=1e-12)
    assert w.p_greater == pytest.approx(0.001299513207284602, rel=1e-9)
    assert w.p_less == pytest.approx(1 - 0.001299513207284602, rel=1e-12)
    w = stats.welch([0.5, 0.52], [0.6, 0.4, 0.55])  # unequal sizes and variances
    assert (w.t, w.df) == (pytest.approx(-0.10943513103291728), pytest.approx(2.1090682219932506))
    assert w.p_greater == pytest.approx(0.5388062154630595, rel=1e-9)


def test_welch_on_constant_samples_is_decided_by_the_sign():
    w = stats.welch([0.59, 0.59], [0.5, 0.5, 0.5])
    assert (w.t, w.p_greater, w.p_less, w.df) == (math.inf, 0.0, 1.0, 3.0)
    tie = stats.welch([0.5, 0.5], [0.5, 0.5])
    assert (tie.t, tie.p_greater) == (0.0, 0.5)
    with pytest.raises(ValueError, match="two values"):
        stats.welch([0.5], [0.5, 0.6])


def test_correlations():
    x, y = [1, 2, 3, 4, 5, 5], [2, 1, 4, 3, 7, 7]  # scipy: pearson 0.8714..., spearman 0.88235...
    assert stats.pearson(x, y) == pytest.approx(0.8714212528966688, rel=1e-12)
    assert stats.spearman(x, y) == pytest.approx(0.8823529411764706, rel=1e-12)
    assert stats.ranks([3, 1, 3, 2]) == [3.5, 1.0, 3.5, 2.0]
    assert stats.pearson([1, 2], [3, 4]) is None  # too few pairs
    assert stats.pearson([1, 1, 1], [1, 2, 3]) is None  # constant
    assert stats.pearson([1, 2, 3], [3, 2, 1]) == pytest.approx(-1.0)


# ------------------------------------------------------------------------------------ claims
def entry(*success: float | None) -> dict:
    """An eval file with these per-seed success rates (seed i -> value i)."""
    return {"mean": {"success": 0.0}, "std": {},
            "per_seed": {str(i): {"success": v, "frames": 1000} for i, v in enumerate(success)}}


HIGH = entry(0.95, 0.97, 0.96, 0.98, 0.94, 0.97, 0.96, 0.95)
MID = entry(0.88, 0.90, 0.87, 0.91, 0.89, 0.86, 0.90, 0.88)
MID_NOISY = entry(0.70, 0.99, 0.80, 0.97, 0.75, 0.99, 0.85, 0.95)


def test_per_seed_values_in_seed_order_without_nulls():
    e = {"per_seed": {"10": {"success": 0.3}, "2": {"success": 0.1}, "1": {"success": None}}}
    def ours(entry):
        return claims.samples_of(claims.seed_values({"p": entry}))["ours"].get("p", [])

    assert ours(e) == [0.1, 0.3]
    assert ours(None) == [] and ours({"mean": {}}) == []


def one(a: dict, op: str, b: dict) -> claims.Result:
    """The result of the single comparison a op b, its own family of one."""
    samples = claims.samples_of(claims.seed_values({"a": a, "b": b}))
    claim = claims.Claim("t", "-", (Comparison("a", op, "b"),))
    return claims.run_family([claim], lambda _c: samples["ours"])[0][0]


@pytest.mark.parametrize("a, op, b, expected", [
    (HIGH, ">", MID, HOLDS),
    (MID, ">", HIGH, FAILS),              # significantly the other way
    (MID_NOISY, ">", MID, NOT_SIGNIFICANT),
    (HIGH, "≥", MID, HOLDS),
    (MID, "≥", HIGH, FAILS),
    (entry(0.88, 0.90, 0.87, 0.91), "≥", entry(0.89, 0.90, 0.88, 0.91), NOT_SIGNIFICANT),
    (entry(0.89, 0.90, 0.88, 0.91), "≥", entry(0.88, 0.90, 0.87, 0.91), HOLDS),
])
def test_verdicts(a, op, b, expected):
    result = one(a, op, b)
    assert result.verdict == expected
    assert (result.n_a, result.n_b) == (len(a["per_seed"]), len(b["per_seed"]))
    assert result.p_holm == result.test.p_greater  # a family of one: Holm changes nothing


def test_not_run_and_too_few_seeds():
    samples = claims.samples_of(claims.seed_values({"a": HIGH, "b": entry(0.5, None)}))
    family = [claims.Claim("t", "-", (Comparison("a", ">", "c"), Comparison("a", ">", "b")))]
    missing, few = claims.run_family(family, lambda _c: samples["ours"])[0]
    assert missing.verdict == NOT_RUN
    assert (few.verdict, few.test, few.n_b) == (TOO_FEW, None, 1)


def test_holm_adjustment():
    assert claims.holm([0.01, 0.04, 0.03]) == pytest.approx([0.03, 0.06, 0.06])
    assert claims.holm([0.5, 0.001]) == pytest.approx([0.5, 0.002])
    assert claims.holm([0.6, 0.9]) == pytest.approx([1.0, 1.0])
    assert claims.holm([]) == []


def test_holm_turns_a_marginal_comparison_not_significant():
    """p ≈ 0.03 alone holds; beside two other comparisons it is adjusted above α."""
    a, b = entry(0.90, 0.92, 0.89, 0.93, 0.90, 0.91), entry(0.88, 0.91, 0.88, 0.90, 0.89, 0.90)
    alone = one(a, ">", b)
    assert alone.test.p_greater < 0.05 and alone.verdict == HOLDS
    samples = claims.samples_of(claims.seed_values({"a": a, "b": b, "hi": HIGH, "mid": MID}))
    family = [claims.Claim("t", "-", (Comparison("a", ">", "b"), Comparison("hi", ">", "mid"),
                                      Comparison("mid", ">", "b")))]
    first = claims.run_family(family, lambda _c: samples["ours"])[0][0]
    assert first.test.p_greater == alone.test.p_greater and first.p_holm > 0.05
    assert first.verdict == NOT_SIGNIFICANT


def test_claim_verdict_combines_comparisons():
    evals = {"dqn-gan-vae": HIGH, "dqn-gan-ae": MID, "dqn-human": entry(*[0.5] * 8)}
    claim, results = claims.check_claims(claims.samples_of(claims.seed_values(evals)))["ours"][0]
    assert claim.text == "DQN: GAN-VAE > GAN-AE > Human"
    assert [r.verdict for r in results] == [HOLDS, HOLDS]
    assert claims.claim_verdict(results) == HOLDS
    evals["dqn-human"] = entry(*[0.99] * 8)
    _, results = claims.check_claims(claims.samples_of(claims.seed_values(evals)))["ours"][0]
    assert claims.claim_verdict(results) == FAILS
    assert claims.claim_verdict([results[0], claims.Result(results[0].comparison, NOT_RUN)]) \
        == NOT_RUN


def test_every_paper_claim_is_listed_with_its_pairs():
    listed = {(c.a, c.op, c.b) for claim in claims.CLAIMS for c in claim.comparisons}
    assert ("ppo-gan-vae", "≥", "ppo-human") in listed
    assert ("ppo-human", ">", "gail-adv") in listed and ("ppo-human", ">", "airl-adv") in listed
    assert ("wdqn-human", ">", "wdqn-keep-human") in listed
    assert ("transfer-dqn-gan-vae-nohotel", ">", "transfer-dqn-human") in listed
    assert ("dqn-gan-vae", ">", "wdqn-gan-vae") in listed
    assert ("wdqn-human", ">", "dqn-human") in listed
    assert ("supervised-tf", ">", "gail-adv") in listed
    curve = [c for c in claims.CLAIMS if c.curve]
    assert [(x.a, x.b) for x in curve[0].comparisons] == [
        ("gail-adv", "ppo-gan-vae"), ("gail-adv", "ppo-human"),
        ("airl-adv", "ppo-gan-vae"), ("airl-adv", "ppo-human")]
    assert ("transfer-dqn-gan-vae-nohotel-nodomain", ">", "transfer-dqn-human") in listed
    # WDQN > WDQN-keep under both readings: the paper's text (corpus) and its code (rule experts)
    assert ("wdqn-rule-human", ">", "wdqn-keep-rule-human") in listed
    assert ("wdqn-rule-gan-ae", ">", "wdqn-keep-rule-gan-ae") in listed
    assert len(claims.CLAIMS) == 11


def test_curve_mean_is_the_area_over_the_first_120k_frames():
    frames = list(range(0, 130_001, 10_000))
    curve = {"frames": frames, "success": [f / 120_000 for f in frames]}  # 0 -> 1 at 120k
    assert claims.curve_mean(curve) == pytest.approx(0.5)
    assert claims.curve_mean({"frames": frames[:6], "success": [0.1] * 6}) is None  # too short


def test_judges_and_curves_become_per_seed_values():
    judges = {"models/policy/dqn-human/seed1": {"convlab1": {"complete": 0.5},
                                                "convlab2": {"success": 0.4}},
              "models/policy/dqn-human/seed0": {"convlab1": {"complete": 0.7}},
              "rule": {"convlab1": {"complete": 0.9}},
              "models/policy/dqn-human/seed9": {"convlab1": {"complete": 0.1}}}  # not evaluated
    frames = list(range(0, 120_001, 20_000))
    curves = {"gail-adv": {0: {"frames": frames, "success": [0.2] * len(frames)}}}
    values = claims.seed_values({"dqn-human": entry(0.88, 0.90)}, judges, curves)
    assert values["dqn-human"]["convlab1"] == {"1": 0.5, "0": 0.7}  # seed 9 left out
    assert values["dqn-human"]["convlab2"] == {"1": 0.4}
    assert values["gail-adv"]["auc"] == {"0": pytest.approx(0.2)}
    assert "rule" not in values
    samples = claims.samples_of(values)
    assert samples["convlab1"]["dqn-human"] == [0.7, 0.5]  # seed order


def test_claims_section_rows():
    evals = {"dqn-gan-vae": HIGH, "dqn-gan-ae": MID, "wdqn-human": MID,
             "wdqn-gan-vae": entry(0.9)}
    samples = claims.samples_of(claims.seed_values(evals))
    md = claims.claims_section(samples, {"dqn-gan-vae": "DQN(GAN-VAE)"})
    assert md.startswith("## Claims of the paper, tested")
    rows = [line for line in md.splitlines() if line.startswith("| ") and "---" not in line][1:]
    assert len(rows) == sum(len(c.comparisons) for c in claims.CLAIMS)
    first = [c.strip() for c in rows[0].strip("|").split(" | ")]
    w = stats.welch(samples["ours"]["dqn-gan-vae"], samples["ours"]["dqn-gan-ae"])
    assert first[0] == "DQN: GAN-VAE > GAN-AE > Human (§5.1, Table 1)"
    assert first[1] == "DQN(GAN-VAE) > dqn-gan-ae" and first[2] == "final"
    assert first[3] == "0.960 ± 0.012 (8)"
    assert first[5] == f"{w.diff:+.3f}" and first[6] == f"{w.t:.2f} ({w.df:.1f})"
    assert first[7] == "< 0.0001" and first[10] == "**holds**"
    assert first[9] == "1.00 [1.00, 1.00]"  # every GAN-VAE seed above every GAN-AE seed
    assert first[11] == NOT_RUN  # its second comparison (GAN-AE > Human) has no dqn-human
    assert first[12] == first[13] == NOT_RUN  # no judge values
    curve_rows = [r for r in rows if "first 120k frames" in r]
    assert len(curve_rows) == 4 and all(r.rstrip(" |").endswith("— | —") for r in curve_rows)


def test_probability_of_improvement_and_its_interval():
    """P(A > B) counts ties one half; its interval is seeded (the same twice), inside [0, 1],
    holds the point, and is absent below two seeds."""
    from dpwa_cli.report import intervals

    assert intervals.prob_improvement([0.5, 0.7], [0.5, 0.6]) == 0.625  # (0.5 + 0 + 1 + 1) / 4
    a, b = [0.61, 0.55, 0.7, 0.64], [0.6, 0.5, 0.52, 0.66, 0.58]
    point, ci = intervals.prob_improvement(a, b), intervals.prob_improvement_interval(a, b)
    assert ci == intervals.prob_improvement_interval(a, b)
    assert 0.0 <= ci[0] <= point <= ci[1] <= 1.0 and ci[0] < ci[1]
    assert intervals.prob_improvement_interval([0.5], b) is None
    assert claims.improvement_cell([], b) == "—"
    assert claims.improvement_cell([0.9], [0.1]) == "1.00"


def test_bootstrap_interval_of_a_mean():
    from dpwa_cli.report import intervals

    values = [0.42, 0.47, 0.51, 0.39, 0.45, 0.5, 0.44, 0.48]
    low, high = intervals.mean_interval(values)
    assert (low, high) == intervals.mean_interval(values)  # seeded
    assert min(values) < low < sum(values) / len(values) < high < max(values)
    assert intervals.mean_interval([0.3, 0.3]) == (0.3, 0.3)
    assert intervals.mean_interval([0.3]) is None
    assert intervals.interval_text((0.1, 0.25)) == "[0.100, 0.250]"


def test_claims_quote_the_mean_the_tables_show():
    """A pair's mean ± std in the Claims section is the evaluate stage's stored summary (what
    the tables round), not a sum over the seeds again: on GAIL's tie of the converged run,
    0.8745, the two ways of summing round to 0.874 and 0.875."""
    seeds = [0.836, 0.839, 0.866, 0.945, 0.849, 0.839, 0.997, 0.825]
    entry = {"per_seed": {str(i): {"success": v} for i, v in enumerate(seeds)},
             "mean": {"success": 0.8745}, "std": {"success": 0.0581}}
    assert claims._sample(seeds, claims.summaries_of({"g": entry})["g"]) == "0.875 ± 0.058 (8)"
    assert claims._sample(seeds) == "0.874 ± 0.058 (8)"  # no stored summary: computed
