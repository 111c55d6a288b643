"""The Claims section: Welch's t-test and the Student-t distribution against reference values
(scipy 1.17's ``scipy.stats.t.sf``, ``scipy.special.betainc`` and ``ttest_ind(equal_var=False)``,
computed once and written here), and the verdicts on hand-made per-seed success rates."""

from __future__ import annotations

import math

import pytest

from dpwa_cli.report import claims, stats
from dpwa_cli.report.claims import FAILS, HOLDS, NOT_RUN, NOT_SIGNIFICANT, TOO_FEW, Comparison

# (t, df, scipy.stats.t.sf(t, df))
T_SF = [(0.0, 3, 0.5), (1.0, 1, 0.25), (2.0, 5, 0.050969739414929174),
        (-1.5, 7.3, 0.912218453598457), (3.5, 13.7, 0.0018204806746017401),
        (10, 2.5, 0.0022207478836537117), (0.3, 100, 0.3823999401501518),
        (-4, 4, 0.9919349550499538)]
# (a, b, x, scipy.special.betainc(a, b, x))
BETAINC = [(0.5, 0.5, 0.3, 0.36901011956554536), (2, 3, 0.4, 0.5247999999999999),
           (10, 0.5, 0.9, 0.15164090963470994), (50, 0.5, 0.99, 0.3173043978741973)]


@pytest.mark.parametrize("t, df, expected", T_SF)
def test_t_survival_matches_reference(t, df, expected):
    assert stats.t_sf(t, df) == pytest.approx(expected, rel=1e-10, abs=1e-14)


@pytest.mark.parametrize("a, b, x, expected", BETAINC)
def test_incomplete_beta_matches_reference(a, b, x, expected):
    assert stats.betainc(a, b, x) == pytest.approx(expected, rel=1e-10)


def test_t_distribution_limits_and_errors():
    assert stats.t_sf(math.inf, 3) == 0.0 and stats.t_sf(-math.inf, 3) == 1.0
    assert stats.t_sf(1.7, 4) + stats.t_sf(-1.7, 4) == pytest.approx(1.0, abs=1e-15)
    # df = 1 is the Cauchy distribution: P(T > t) = 1/2 - atan(t)/pi
    assert stats.t_sf(2.5, 1) == pytest.approx(0.5 - math.atan(2.5) / math.pi, rel=1e-12)
    with pytest.raises(ValueError):
        stats.t_sf(1.0, 0)
    with pytest.raises(ValueError):
        stats.betainc(1.0, 1.0, 1.5)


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
    assert first[7] == "< 0.0001" and first[9] == "**holds**"
    assert first[10] == NOT_RUN  # its second comparison (GAN-AE > Human) has no dqn-human
    assert first[11] == first[12] == NOT_RUN  # no judge values
    curve_rows = [r for r in rows if "first 120k frames" in r]
    assert len(curve_rows) == 4 and all(r.rstrip(" |").endswith("— | —") for r in curve_rows)


def test_claims_quote_the_mean_the_tables_show():
    """A pair's mean ± std in the Claims section is the evaluate stage's stored summary (what
    the tables round), not a sum over the seeds again: on GAIL's tie of the converged run,
    0.8745, the two ways of summing round to 0.874 and 0.875."""
    seeds = [0.836, 0.839, 0.866, 0.945, 0.849, 0.839, 0.997, 0.825]
    entry = {"per_seed": {str(i): {"success": v} for i, v in enumerate(seeds)},
             "mean": {"success": 0.8745}, "std": {"success": 0.0581}}
    assert claims._sample(seeds, claims.summaries_of({"g": entry})["g"]) == "0.875 ± 0.058 (8)"
    assert claims._sample(seeds) == "0.874 ± 0.058 (8)"  # no stored summary: computed
