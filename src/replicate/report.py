"""``python -m replicate.report``: regenerate the report's tables from ``data/results`` and the schemas.

The report, ``paper/README.md``, is prose around generated blocks delimited by
``<!-- BEGIN name -->`` and ``<!-- END name -->``; this command rewrites every block:

* ``abstract``: the abstract, every number and status in it from the results (:func:`abstract_block`);
* ``claims``: every claim of :mod:`replicate.claims`, our measurement with its CI, the
  status measured on the pooled runs (flagged where it differs from the one recorded) and on
  each of two seed blocks, why, and its robustness;
* ``revisions``: every claim whose rule was revised after its numbers were seen, with its
  earlier verdict;
* ``parameters``: every model parameter and hyper-parameter with its value, unit and source
  or the assumption behind it, from the field metadata of the schemas (:mod:`replicate.schema`);
* ``table5``: Table 5 as measured, from ``data/results/table5/table5.md``;
* ``learning_definitions``: the learning-time claim under every definition of
  :data:`replicate.learning.DEFINITIONS`, with the single-run odds of the paper's pattern;
* ``fidelity``: the same claim across the model's state spaces, discount factors and batteries;
* ``reward_zoo``: the reward zoo's leaderboard, what ranks first and which rewards cannot adapt.

So the report's numbers cannot drift from the results: rerun the experiments, then this.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import numpy as np

from replicate.analysis.buoy import uninformative_definitions
from replicate.claims import STATUSES, evaluate, load_results
from replicate.claims.buoy import reduction_text
from replicate.claims.registry import block_statuses, interval


def table(head: str, rows) -> str:
    """A Markdown table: the header ``head`` (its cells separated by ``|``), then a line per row
    of cells, a ``|`` inside a cell escaped (``|Q_T - Q*|`` would end it)."""
    lines = (" | ".join(str(cell).replace("|", "\\|") for cell in row) for row in rows)
    rule = "|" + "---|" * (head.count("|") + 1)
    return "\n".join([f"| {head} |", rule, *(f"| {line} |" for line in lines)])


def claims_block(results: dict, evaluated=None, by_block=None) -> str:
    """The claims table: claim, the paper's statement, our measurement with its CI and its
    status on the pooled runs (flagged where it differs from the one recorded), its status on
    each seed block (:func:`replicate.claims.registry.block_statuses`), why (and the rule's
    revision, if any), and how far the verdict can be leaned on (:func:`robustness`; a claim
    whose blocks differ from each other or from the pooled runs is fragile); ``evaluated``:
    :func:`evaluate`'s, if already made; ``by_block``: a callable giving the blocks' statuses
    computed elsewhere (the main job's workers), if any."""
    from replicate.experiments import from_runs

    by_block, rows = by_block() if by_block else block_statuses(results, from_runs()), []
    for claim, measured in evaluated or evaluate(results):
        pooled, blocks = measured.status if measured else None, by_block[claim.id]
        if measured is None:
            found, status = "not run", f"{claim.expected} (recorded)"
        else:
            flag = "" if pooled == claim.expected else f" **(differs from the recorded {claim.expected})**"
            found, status = measured.evidence, f"**{pooled}**{flag}"
        named = "; ".join(f"block {k} {s or 'not judged'}" for k, s in enumerate(blocks, 1))
        fragile = f"fragile: the seed blocks and the pooled runs differ ({named}; pooled {pooled}); " * (
            len({*blocks, pooled} - {None}) > 1
        )
        why = claim.why + (f" *{claim.revised}*" if claim.revised else "")
        judged = "; ".join(s or "not judged" for s in blocks)
        rows.append(
            [f"`{claim.id}`", claim.statement, found, status, judged, why, fragile + robustness(claim, results, pooled)]
        )
    head = "claim | the paper says | we measure (95 % CI), pooled runs | status | seed blocks 1, 2 | why | robustness"
    return table(head, rows) + (
        "\n\nSeed blocks: each experiment's runs split in two halves (block 1 the first, block 2 the second); run i "
        "draws its seeds from (seed, i) alone, so the blocks are independent and pooled they are the experiment's runs. "
        "A claim's status is its pooled runs'; a claim whose blocks differ, or differ from the pooled runs, is fragile."
    )


#: The sensitivity experiments that rerun claims: (experiment, table), a row per variation and
#: claim with its status, the default's under ``variation == "default"``.
SENSITIVITY_TABLES = (("body_sensitivity", "sensitivity"), ("learning_time_sensitivity", "claims"))


def robustness(claim, results: dict, pooled: str | None = None) -> str:
    """The claim's status in every variation of the sensitivity experiment that reruns it
    (``body_sensitivity``: one change at a time of the unreported parameters, the readings and
    beta; ``learning_time_sensitivity``: of the buoy's load assumptions), the variations that
    change it named, its default case's status where it is not ``pooled`` (that experiment runs
    fewer seeds), and the claim's own assessment (``claim.robustness``) where it has one; for a
    claim no such experiment reruns, that assessment alone."""
    for experiment, name in SENSITIVITY_TABLES:
        table = results.get(experiment, {}).get(name)
        rows = None if table is None else table[table["claim"] == claim.id]
        if rows is not None and not rows.empty:
            break
    else:
        return claim.robustness + " (by hand: no sensitivity run reruns it)"
    default = rows.loc[rows["variation"] == "default", "status"].iloc[0]
    varied = rows[rows["variation"] != "default"]
    moved = varied[varied["status"] != default]
    fewer = f" (its default case, on fewer seeds, is {default}; the pooled runs' {pooled})" * (
        pooled not in (None, default)
    )
    by_hand = "" if claim.robustness == "not assessed" else f"; by hand: {claim.robustness}"
    if moved.empty:
        return f"robust: {default} in all {len(varied)} variations of {experiment}{fewer}{by_hand}"
    changes = "; ".join(f"{v}: {s}" for v, s in zip(moved["variation"], moved["status"]))
    return (
        f"fragile: {default} by default, other in {len(moved)} of {len(varied)} variations of {experiment} "
        f"({changes}){fewer}{by_hand}"
    )


def table5_block(results_root: Path) -> str:
    path = Path(results_root) / "table5" / "table5.md"
    return path.read_text().strip() if path.exists() else "(run `python -m replicate +exp=table5`)"


def _days(value: float) -> str:
    return "not reached" if not np.isfinite(value) else f"{value:.1f}"


def learning_definitions_block(results: dict) -> str:
    """The learning-time claim under every definition (``learning_time/definitions.csv`` and
    ``definition_reductions.csv``): per definition and battery, each reward's learned fraction
    and median, the paired reduction of the restricted mean, and the single-run odds; an
    uninformative definition (:func:`replicate.analysis.buoy.uninformative_definitions`) is
    flagged with its reason."""
    lt = results.get("learning_time", {})
    if "definition_reductions" not in lt:
        return "(run `python -m replicate +exp=learning_time`)"
    by_reward = lt["definitions"].set_index(["capacity_ah", "definition", "reward"])
    texts, left_out, rows = {}, uninformative_definitions(lt["definitions"]), []
    for r in lt["definition_reductions"].itertuples():
        texts.setdefault(r.definition, r.text)
        groups = (by_reward.loc[(r.capacity_ah, r.definition, reward)] for reward in ("R6", "R7"))
        learnt = [
            f"{g.learned_fraction:.0%}, {_days(g.median_days)} [{_days(g.median_ci_low)}, {_days(g.median_ci_high)}]"
            for g in groups
        ]
        odds = [
            interval(getattr(r, o), getattr(r, f"{o}_low"), getattr(r, f"{o}_high"), ".0%")
            for o in ("odds_paper_times", "odds_reduction_81")
        ]
        name = f"{r.definition} ({left_out[r.definition]})" if r.definition in left_out else r.definition
        rows.append([name, f"{r.capacity_ah:g} Ah", *learnt, reduction_text(r), *odds])
    head = (
        "definition | battery | R6 learnt, median days [95 % CI] | R7 learnt, median days [95 % CI] | reduction R7 "
        f"vs R6, restricted mean (tau = {lt['definition_reductions']['window_days'].max():g} d) [95 % CI] | pairs "
        "showing R6 > 14 d and R7 < 3 d | pairs showing a reduction >= 81 %"
    )
    return "\n".join(
        [table(head, rows), "", "Definitions:", ""] + [f"- **{name}**: {text}." for name, text in texts.items()]
    )


def fidelity_block(results: dict) -> str:
    """The learning-time claim across the model's fidelity variations (state space, gamma,
    battery), from ``learning_time_sensitivity/fidelity.csv``: per variation and battery the
    paired reduction under the regret definition, the largest under any informative definition, and
    whether the optimal policies of R6 and R7 differ anywhere."""
    fidelity = results.get("learning_time_sensitivity", {}).get("fidelity")
    if fidelity is None:
        return "(run `python -m replicate +exp=learning_time_sensitivity`)"
    rows = []
    for (variation, cap), g in fidelity.groupby(["variation", "capacity_ah"], sort=False):
        regret = g[g["definition"] == "regret"].iloc[0]
        informative = g[~g["definition"].isin(uninformative_definitions(fidelity[fidelity["variation"] == variation]))]
        best = informative.loc[informative["reduction"].idxmax()]
        cells = [variation, f"{cap:g} Ah", int(regret.n_states), f"{regret.gamma:g}", reduction_text(regret)]
        rows.append(
            [*cells, f"{reduction_text(best)} ({best.definition})", "yes" if regret.optimal_policies_differ else "no"]
        )
    head = (
        "variation | battery | states | gamma | reduction R7 vs R6, regret [95 % CI] | largest under any informative "
        "definition [95 % CI] | optimal policies of R6 and R7 differ"
    )
    return table(head, rows)


def rho_sweep_block(results: dict) -> str:
    """The rho sweep (``rho_sweep/comparison.csv``, ``arms.csv``, ``dominance.csv``): per battery
    and arm, the trade-off's two measures, the learning time against the arm's own optimum, and
    who dominates whom against R6 and R7 (paired by weather)."""
    sweep = results.get("rho_sweep", {})
    if not {"comparison", "arms", "dominance"} <= set(sweep):
        return "(run `python -m replicate +exp=rho_sweep`)"
    by_metric = sweep["comparison"].set_index(["capacity_ah", "reward", "metric"])["text"]
    dominance = sweep["dominance"].set_index(["capacity_ah", "reward", "against"])["dominates"]
    metrics = ("mean_fs", "fraction_below_25", "emptied_fraction", "learned_fraction", "median_learning_days")
    rows = []
    for cap in sorted(sweep["comparison"]["capacity_ah"].unique(), reverse=True):
        for arm in sweep["arms"].itertuples():
            rho = "B" if arm.reward == "R7" else ", ".join(f"{getattr(arm, f'rho{i}'):g}" for i in range(1, 5))
            cells = [by_metric[(cap, arm.reward, m)] for m in metrics]
            against = [dominance.get((cap, arm.reward, ref), "") for ref in ("R6", "R7")]
            rows.append([f"{cap:g} Ah", arm.reward, rho, *cells, *against])
    head = (
        "battery | arm | rho | mean Fs | time below 25 % | runs emptying the battery | learnt | median learning time "
        "(days) | dominance vs R6 | vs R7"
    )
    return table(head, rows)


def reward_zoo_block(results: dict) -> str:
    """The reward zoo (``reward_zoo/leaderboard.csv``, ``measures.csv``, ``adaptation.csv``): what ranks
    first on each node and by which measure, where R6 and R7 stand, which rewards cannot adapt and why."""
    from replicate.experiments.reward_zoo import MEASURES, RANDOM

    zoo = results.get("reward_zoo", {})
    if not {"leaderboard", "measures", "adaptation", "anchors"} <= set(zoo):
        return "(run `python -m replicate +exp=reward_zoo`)"
    board, measures = zoo["leaderboard"], zoo["measures"]
    spans = ", ".join(f"{a.scenario} {a.random:.3f} to {a.optimum:.3f}" for a in zoo["anchors"].itertuples())
    lines = [f"- The score's anchors, QoS of the random policy to the QoS optimum: {spans}."]
    for node, g in board.groupby("node", sort=False):
        top = g.sort_values("rank").iloc[0]
        iqm = interval(top.iqm, top.iqm_ci_low, top.iqm_ci_high, ".3f")
        lines.append(
            f"- **{node} node**: first by the IQM of the normalised QoS: **{top.reward}** ({top.source}), {iqm}, "
            f"rank CI [{top.rank_ci_low:.0f}, {top.rank_ci_high:.0f}] of {len(g)}."
        )
    for scenario, g in measures[measures["reward"] != RANDOM].groupby("scenario", sort=False):
        firsts = []
        for _, metric, _, better, head in MEASURES:
            m = g[g["metric"] == metric]
            if len(m):
                best = m.loc[m["value"].idxmax() if better == "max" else m["value"].idxmin()]
                firsts.append(f"{head}: {best.reward} ({best.text})")
        lines.append(f"- {scenario}, first by each measure (of tied rewards the first listed): {'; '.join(firsts)}.")
    buoy = board[board["node"] == "buoy"]
    stand = [
        f"{r.reward} rank {r.rank:.0f} [{r.rank_ci_low:.0f}, {r.rank_ci_high:.0f}]"
        for r in buoy.itertuples()
        if r.reward in ("R6", "R7")
    ]
    lines.append(f"- The paper's buoy rewards among the {len(buoy)} on the buoy: " + ", ".join(stand) + ".")
    cannot = zoo["adaptation"][~zoo["adaptation"]["adapts"].astype(bool)]
    lines += [f"- Cannot adapt ({r.scenario}): {r.verdict}" for r in cannot.itertuples()]
    return "\n".join(lines)


def revisions_block() -> str:
    """Every claim whose rule was revised after its numbers had been seen (``Claim.revised``):
    when, why and the earlier verdict, beside today's; and how many claims keep their first rule."""
    from replicate.claims import CLAIMS

    revised = [c for c in CLAIMS if c.revised]
    head = "claim | status now | the revision, and the verdict before it"
    return table(head, ([f"`{c.id}`", c.expected, c.revised] for c in revised)) + (
        f"\n\n{len(revised)} of {len(CLAIMS)} rules were written or revised after their numbers had been seen. The other "
        f"{len(CLAIMS) - len(revised)} keep the rule they were first written with; the history does not show whether each was written "
        "before its numbers were first computed, so this report does not say so."
    )


def abstract_block(results: dict, evaluated=None) -> str:
    """The abstract: what was done and found, each number and each claim's status (in brackets)
    read from the results (``evaluated``: :func:`evaluate`'s, if already made); the reasons given
    are the claims' own arguments, which hold whatever the numbers."""
    from replicate import paper
    from replicate.claims.buoy import BUOY_FIGURES, reduction_verdicts

    s = {c.id: m.status for c, m in evaluated or evaluate(results) if m is not None}
    try:  # a claim's status (s[id]) or an experiment's table not in the results: KeyError
        n_body, n_buoy = results["fig3"]["consumption"]["run"].nunique(), len(results["fig4"]["per_seed"])
        rho = [results[name]["per_seed"]["fs_battery_spearman"].mean() for name in BUOY_FIGURES]
        lt, fidelity = results["learning_time"], results["learning_time_sensitivity"]["fidelity"]
        sweep = results["rho_sweep"]
        tally = ", ".join(f"{n} {v}" for v in STATUSES if (n := list(s.values()).count(v)))
        regret = fidelity[(fidelity["definition"] == "regret") & (fidelity["variation"] != "default")]
        constants = set(sweep["arms"].loc[sweep["arms"]["family"] == "constant rho (R2)", "reward"])
        against = sweep["dominance"][sweep["dominance"]["reward"].isin(constants)]
        won, lost = ((against["dominates"] == against[side]).sum() for side in ("against", "reward"))
        medians = " and ".join(f"{r.text} with {r.capacity_ah:g} Ah" for r in lt["median_reduction"].itertuples())
        informative, left_out, reach, faster = reduction_verdicts(lt)
        fastest = informative[informative["definition"].isin(faster)]
        best = f", by at most {reduction_text(fastest.loc[fastest['reduction'].idxmax()])}" if len(fastest) else ""
        days, rho_paper, claimed = paper.LEARNING_DAYS, ", ".join(f"{v:g}" for v in paper.RHO), paper.REDUCTION * 100
        return (
            f"We rebuilt both case studies of the paper from its text and from public component data, and judged each "
            f"of its {len(s)} claims (one row each below; their statuses: {tally}) over {n_body} independent runs "
            f"on the body node and {n_buoy} on the buoy, with 95 % bootstrap confidence intervals and a rule for each "
            "verdict written in its check; the rules revised after their numbers were seen are listed with their "
            'earlier verdicts (section "Rules revised after the numbers were seen"). A claim\'s status is in brackets. '
            f"On the body sensor node: survival for a week ({s['fig3.all_survive_a_week']}), R3's flat consumption "
            f"({s['fig3.r3_flat']}) and Table 5's energy ranking ({s['table5.energy_consumption']}); the central claim "
            "that the beta-balanced rewards R1 and R2 raise consumption when more energy is harvested "
            f"(R1 {s['fig3.r1_adapts']}, R2 {s['fig3.r2_adapts']}): both rewards are a term in the action plus a term "
            "in the harvest, so their best action is the same in every activity, as the model's oracle confirms; R5, "
            f"which couples the action to the wearer's motion, adapts ({s['fig3.r5_adapts']}). On the solar buoy the "
            f"measurement frequency follows the battery level ({s['buoy.frequency_follows_battery']}: mean Spearman "
            f"rho(B, Fs) {min(rho):.2f} to {max(rho):.2f} over Figures 4-8, against a threshold of {paper.TRACKING_RHO:g} "
            f"set after the first of these numbers were published). The headline claim, that R7 learns in under "
            f"{days['R7']:g} days where R6 needs more than {days['R6']:g} (a reduction of {claimed:.0f} %), is judged "
            f"under {informative['definition'].nunique()} informative definitions of learning time ({len(left_out)} more "
            f"hold from the start in most runs and are shown, not counted) ({s['learning_time.reduction_81']}): it reaches "
            f"{claimed:.0f} % under {len(reach)} of them, and R7 is surely faster on both batteries under {len(faster)}{best}; "
            "judged on "
            f"the Kaplan-Meier fractions, R7 learnt by day {days['R7']:g} ({s['fig6.r7_learns_in_three_days']}) and R6 not "
            f"learnt by day {days['R6']:g} ({s['fig4.r6_needs_two_weeks']}). In the {len(regret)} other cases of the "
            "fidelity table (state spaces, discount factors, load assumptions, batteries) R7 is surely faster (regret "
            f"definition) in {(regret['ci_low'] > 0).sum()} and reaches {claimed:.0f} % in "
            f"{(regret['ci_high'] >= paper.REDUCTION).sum()}: "
            "value iteration shows that R6 and R7 prescribe the same action wherever the battery usually is, so both "
            f"learn the same thing at the same pace, and at most {informative['odds_paper_times'].max() * 100:.0f} % of pairs of "
            f"runs on the same weather show the paper's pattern; the reduction of the censored median learning times "
            f"is {medians}. A sweep of R6's rho tests the paper's ({rho_paper}) as its best ({s['fig4.rho_best']}), and R6 "
            f"and R7 against a constant balance (R2 carried to the buoy) win {won} of {len(against)} comparisons and lose "
            f"{lost} ({s['conclusion.r6_r7_better_than_r1_r2']}). Where the paper leaves a choice open, the deviation "
            "table says which reading we took and which experiment tests its effect."
        )
    except KeyError:
        return "(run `python -m replicate.all`: the abstract reads every experiment's results)"


def blocks(results: dict, results_root: Path, by_block=None) -> dict[str, str]:
    """Every generated block of the report, from the results (``by_block``: :func:`claims_block`'s)."""
    from replicate.schema import parameter_table

    evaluated = evaluate(results)  # once: the abstract and the claims table give the same measurements
    return {
        "abstract": abstract_block(results, evaluated),
        "claims": claims_block(results, evaluated, by_block),
        "revisions": revisions_block(),
        "parameters": parameter_table(),
        "table5": table5_block(results_root),
        "learning_definitions": learning_definitions_block(results),
        "fidelity": fidelity_block(results),
        "rho_sweep": rho_sweep_block(results),
        "reward_zoo": reward_zoo_block(results),
    }


def fill(text: str, contents: dict[str, str]) -> str:
    """Replace the content of each ``<!-- BEGIN name -->`` ... ``<!-- END name -->`` block."""
    for name, content in contents.items():
        pattern = re.compile(rf"(<!-- BEGIN {name} -->\n).*?(<!-- END {name} -->)", re.S)
        if not pattern.search(text):
            raise ValueError(f"the report has no block {name!r}")
        text = pattern.sub(lambda m: m.group(1) + content + "\n" + m.group(2), text)
    return text


def main(argv=None, by_block=None) -> int:
    """Regenerate the report (``argv``: [report, results folder]); ``by_block``: :func:`claims_block`'s."""
    argv = sys.argv[1:] if argv is None else argv
    report = Path(argv[0] if argv else "paper/README.md")
    results_root = Path(argv[1] if len(argv) > 1 else "data/results")
    if not report.exists() or not results_root.is_dir():
        print(
            f"error: needs the report {report} and the results folder {results_root} "
            "(run from the repository root, after python -m replicate.all)",
            file=sys.stderr,
        )
        return 2
    from replicate.errors import ConfigError
    from replicate.experiments import EXPERIMENTS
    from replicate.jobs import differing_keys

    try:  # only the experiments' own configurations: a run of another writes a folder of its own
        results = load_results(results_root, list(EXPERIMENTS), differs=differing_keys)
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    text = fill(report.read_text(), blocks(results, results_root, by_block))
    report.write_text(text)
    print(f"report: {report} regenerated from {results_root}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
