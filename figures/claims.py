"""The paper's claims, each checked on the grids' eval scores: tables.md's section "The paper's
claims, checked on the eval scores"."""

import math

import numpy as np

# this folder, as below
from stats import COIN_MEETING, PAIRING_RULE, compare, seeds_to_resolve, used_intervals
from tables import fmt_interval, other_reading, reading
from tasks import label


def seeds_needed(pairs):
    """'; seeds per setting to resolve it: N from γ = 0.7, M from γ = 0.9' for pairs [(name,
    comparison, a, b, margin)], the seeds_to_resolve of each (margin None: the measured
    difference)."""
    parts = []
    for name, comparison, a, b, margin in pairs:
        n = seeds_to_resolve(comparison, a, b, margin)
        count = "more than 1,000" if n == math.inf else f"{n}"
        parts.append(f"{count} from {name}")
    if not parts:
        return ""
    return "; seeds per setting to resolve it: " + ", ".join(parts)


EVAL_UNITS = {"tetris": "greedy lines per game", "arm_episodic": "success ratio",
              "arm_continuing": "paths per episode"}
NAMES = {"tetris": "Tetris", "arm_episodic": "episodic arm", "arm_continuing": "continuing arm"}


def short_reading(comparison):
    """The reading a verdict uses, in short: '-8.74 [-44, +26.5] (unpaired)', the difference and
    its t (or Welch) CI."""
    low, high = used_intervals(comparison)[0]
    difference = comparison["diff"]
    if comparison["uses"] == "paired":
        difference = comparison["paired_diff"]
    return f"{difference:+.3g} [{low:+.3g}, {high:+.3g}] ({comparison['uses']})"


def claims_table(rows, skipped):
    """The paper's claims, each checked on the grids' eval scores, as a table of claim_rows' rows
    and the tasks it skipped. A difference counts as resolved only where both CIs of the reading
    the pairing rule picks exclude 0 (stats.compare); otherwise the verdict says 'not
    resolved'."""
    if not rows:
        return ""
    lines = ["### The paper's claims, checked on the eval scores", "",
             "Eval score: each finished run's mean over the evaluations in its last 20% of steps. "
             f"Each difference is read two ways, and the verdict uses one: {PAIRING_RULE}; "
             "where the other reading disagrees, the verdict says what that one gives. It is "
             "resolved where both 95% CIs of that reading exclude 0 (paired: the t and the "
             "bootstrap CI of the mean per-seed difference; unpaired: Welch's t and the bootstrap "
             "CI); means are shown with their Student t CI. The "
             "rules: *beats every fixed γ*, adaptive resolved above each; *near the best*, both "
             "CIs of adaptive − best within ±10% of the best's score; *γ1 meets near the "
             "best*, the fixed γ nearest the mean meeting γ1 is the best or tied with it (not "
             "resolved below it), while some fixed γ is resolved below the best (with the verdict "
             f"a fair coin's mean meeting point, {COIN_MEETING:.3f}, would get: the yardstick of "
             "the coin-flip table); *the highest fixed γ is best* (the paper's Figure 12), no "
             "fixed γ resolved above it; *γ = 0.99 is worst* (the paper's Figure 14), resolved "
             "below every other setting, the increasing schedule included. A task none of whose "
             "settings is resolved above its floor (the arm's straight line, scored on the same "
             "seeds' evaluation episodes, read as two settings are) gets no verdicts: \"no "
             "verdict: no setting learns\". Where a verdict stays "
             "open, it gives the seeds it would need: the fewest seeds per setting at which the t "
             "interval of the reading used would exclude 0 (for *near the best*: lie within the "
             "±10% band, or wholly outside it where the difference is outside), were the seeds' "
             "difference and spread to stay as measured (a projection from few seeds, not a "
             "promise).", "",
             "| claim | task | measured | verdict |", "|---|---|---|---|"]
    for row in rows:
        lines.append(f"| {row['claim']} | {row['task']} | {row['measured']} | {row['verdict']} |")
    if skipped:
        lines += ["", "Not checked (a setting with fewer than 2 finished seeds, or no adaptive "
                  f"row): {', '.join(skipped)}."]
    return "\n".join(lines) + "\n"


def claims_brief(rows):
    """The claims table in short, for the README, from claim_rows' rows: each claim's verdict and
    the difference (or the meeting point) it rests on. '' where no claim could be checked."""
    if not rows:
        return ""
    lines = ["### The paper's claims in brief", "",
             "Each claim's verdict and the numbers it rests on, from each finished run's eval "
             "score (Tetris: greedy lines per game; episodic arm: success ratio; continuing arm: "
             "paths per episode). A difference is given with the 95% interval of the reading the "
             "verdict uses, paired or unpaired. The full table, with both readings, the rules "
             "and the seeds an open verdict would need: \"The paper's claims, checked on the eval "
             "scores\".", "",
             "| claim | task | verdict | on what |", "|---|---|---|---|"]
    for row in rows:
        # the verdict's word in bold and its reason, without the seeds an open one would need
        word, _, reason = row["verdict"].partition(": ")
        reason = reason.split("; ")[0]
        lines.append(f"| {row['claim']} | {row['task']} | **{word}**: {reason} | {row['brief']} |")
    return "\n".join(lines) + "\n"


def learners(by_seed, floor):
    """The settings resolved above the floor: each setting's seeds against the floor controller's
    scores on the same seeds' evaluation episodes ({seed: score}), read as compare reads any two
    settings."""
    above = []
    for setting, values in by_seed.items():
        shared = {seed: floor[seed] for seed in values if seed in floor}
        if len(shared) >= 2 and compare(values, shared)["sign"] > 0:
            above.append(setting)
    return above


def no_setting_learns(task_rows, floor):
    """task_rows with every verdict replaced by 'no verdict: no setting learns': a claim ranks
    settings, and none of them is resolved above the floor (its mean score given)."""
    mean_floor = np.mean(list(floor.values()))
    verdict = ("no verdict: no setting learns (none is resolved above the straight line, "
               f"{mean_floor:.3g})")
    return [dict(row, verdict=verdict) for row in task_rows]


def claim_rows(results, floors=None):
    """The claims' rows, each a dict of claim, task, measured and verdict (as claims_table gives
    them) and brief (the numbers in short), and the tasks not checked, from results {task: (eval
    scores {setting: {seed: score}} (or a list in seed order), final gamma1 {setting: {seed:
    g}})}. floors: {task: {seed: the floor controller's score}} where a task has one (the arm's
    straight line); a task none of whose settings is resolved above it gets no verdicts."""
    floors = floors or {}
    rows = []
    skipped = []
    for task, (given, finals) in results.items():
        first_row = len(rows)
        by_seed = {}
        for setting, values in given.items():
            if isinstance(values, dict):
                by_seed[setting] = values
            else:  # a list in seed order
                by_seed[setting] = dict(enumerate(values, 1))
        scores = {setting: list(values.values()) for setting, values in by_seed.items()}
        fixed = {k: v for k, v in scores.items() if k.startswith("fixed")}
        if "adaptive" not in scores or len(fixed) < 2 or min(map(len, scores.values())) < 2:
            skipped.append(NAMES[task])
            continue
        ranked = sorted(fixed, key=lambda k: -np.mean(fixed[k]))
        best = ranked[0]
        against = {k: compare(by_seed["adaptive"], by_seed[k]) for k in ranked}
        measured = (f"adaptive {fmt_interval(scores['adaptive'])}; best fixed, {label(best)}, "
                    f"{fmt_interval(fixed[best])}; "
                    f"adaptive − it: {reading(against[best])}")
        if task == "arm_episodic":
            band = 0.1 * np.mean(fixed[best])
            # both intervals of the reading used must lie in the band
            first, second = used_intervals(against[best])
            lo, hi = min(first[0], second[0]), max(first[1], second[1])
            # the measured difference's distance to the band's nearer edge: the half-width at which
            # the interval would lie inside the band (holds) or wholly outside it (fails)
            to_edge = abs(band - abs(against[best]["diff"]))
            verdict = ("holds: both CIs lie within ±10% of the best's score"
                       if -band <= lo and hi <= band
                       else "fails: adaptive is more than 10% below the best" if hi < -band
                       else "fails the other way: adaptive is more than 10% above the best"
                       if lo > band
                       else "not resolved: a CI reaches past ±10% of the best's score"
                       + seeds_needed([(label(best), against[best], by_seed["adaptive"],
                                        by_seed[best], to_edge)]))
            brief = (f"adaptive − {label(best)} (the best fixed γ): "
                     f"{short_reading(against[best])}; the claim's band: ±{band:.3g}")
            rows.append(dict(claim="adaptive is near the best fixed γ", task=NAMES[task],
                             measured=measured, verdict=verdict, brief=brief))
        else:
            beaten = [k for k in ranked if against[k]["sign"] > 0]
            below = [k for k in ranked if against[k]["sign"] < 0]
            verdict = ("holds: above every fixed γ" if len(beaten) == len(ranked) else
                       f"fails: below {', '.join(label(k) for k in below)}" if below else
                       f"not resolved: above {len(beaten)} of {len(ranked)} fixed γ, not resolved "
                       f"from {', '.join(label(k) for k in ranked if k not in beaten)}"
                       + seeds_needed([(label(k), against[k], by_seed["adaptive"], by_seed[k], None)
                                       for k in ranked if k not in beaten]))
            verdict += other_reading(against[best], f"adaptive above {label(best)}",
                                     f"adaptive below {label(best)}")
            brief = f"adaptive − {label(best)} (the best fixed γ): {short_reading(against[best])}"
            rows.append(dict(claim="adaptive beats every fixed γ", task=NAMES[task],
                             measured=measured, verdict=verdict, brief=brief))
        met = np.array(list(finals["adaptive"].values()))
        # the fixed gamma not resolved below the best (its mean is the highest; with seeds not
        # all shared a paired reading may even put another above it)
        top = [k for k in ranked
               if k == best or compare(by_seed[best], by_seed[k])["sign"] <= 0]
        def nearest_fixed(gamma):
            return f"fixed{min((float(k[5:]) for k in fixed), key=lambda g: abs(g - gamma))!r}"
        def meets_near_best(gamma):
            """(kind, verdict) for a mean meeting point gamma."""
            nearest = nearest_fixed(gamma)
            if nearest not in top:
                return "fails", (f"fails: the nearest fixed γ, {nearest[5:]}, is resolved below "
                                 "the best")
            if len(top) == len(fixed):
                return "not resolved", "not resolved: no fixed γ is resolved from the best"
            below = ", ".join(k[5:] for k in ranked if k not in top)
            return "holds", (f"holds: the nearest fixed γ, {nearest[5:]}, is the best"
                             if nearest == best else
                             f"holds: the nearest fixed γ, {nearest[5:]}, is tied with the best, "
                             f"{best[5:]}; resolved below it: {below}")
        coin_kind = meets_near_best(COIN_MEETING)[0]
        coin = {"holds": "hold too", "fails": "fail", "not resolved": "not be resolved"}[coin_kind]
        measured = (f"final γ1 {fmt_interval(met)}; fixed γ by mean score: "
                    f"{', '.join(k[5:] for k in ranked)}; tied with the best: "
                    f"{', '.join(k[5:] for k in top)}; a fair coin's mean meeting point, "
                    f"{COIN_MEETING:.3f} (nearest {nearest_fixed(COIN_MEETING)[5:]}), would "
                    f"{coin}")
        coin_brief = {"holds": "would pass too", "fails": "would fail",
                      "not resolved": "would be open too"}[coin_kind]
        brief = (f"γ1 met at {met.mean():.3g} on average, nearest γ = "
                 f"{nearest_fixed(met.mean())[5:]}; the best fixed γ: {label(best)}; a fair "
                 f"coin's meeting point, {COIN_MEETING:.3f}, {coin_brief}")
        rows.append(dict(claim="γ1 meets near the best fixed γ", task=NAMES[task],
                         measured=measured, verdict=meets_near_best(met.mean())[1], brief=brief))
        if task == "arm_episodic":
            highest = max(fixed, key=lambda k: float(k[5:]))
            over_highest = {k: compare(by_seed[k], by_seed[highest]) for k in ranked}
            above = [k for k in ranked if over_highest[k]["sign"] > 0]
            verdict = (f"fails: below {', '.join(label(k) for k in above)}" if above else
                       f"holds: {label(highest)} has the best mean" if highest == best else
                       f"not resolved: {label(best)} has the higher mean"
                       + seeds_needed([(label(best), over_highest[best], by_seed[best],
                                        by_seed[highest], None)]))
            verdict += other_reading(over_highest[best], f"{label(best)} above {label(highest)}",
                                     f"{label(best)} below {label(highest)}")
            measured = (f"{label(highest)} {fmt_interval(fixed[highest])}; best fixed, "
                        f"{label(best)}, {fmt_interval(fixed[best])}; it − {label(highest)}: "
                        f"{reading(over_highest[best])}")
            # the runner-up against the highest gamma where that is the best, else the best
            rival = best
            if highest == best:
                rival = ranked[1]
            brief = (f"{label(highest)} scores {np.mean(fixed[highest]):.3g}; {label(rival)} − "
                     f"{label(highest)}: {short_reading(over_highest[rival])}")
            rows.append(dict(claim="the highest fixed γ is best", task=NAMES[task],
                             measured=measured, verdict=verdict, brief=brief))
        if task == "arm_continuing" and "fixed0.99" in fixed:
            others = sorted((k for k in scores if k != "fixed0.99"),
                            key=lambda k: np.mean(scores[k]))
            worst = others[0]  # the lowest of the others
            over_099 = {k: compare(by_seed[k], by_seed["fixed0.99"]) for k in others}
            above = [k for k in others if over_099[k]["sign"] > 0]
            below = [k for k in others if over_099[k]["sign"] < 0]
            verdict = ("holds: below every other setting" if len(above) == len(others) else
                       f"fails: above {', '.join(label(k) for k in below)}" if below else
                       f"not resolved: below {len(above)} of {len(others)} other settings, not "
                       f"resolved from {', '.join(label(k) for k in others if k not in above)}"
                       + seeds_needed([(label(k), over_099[k], by_seed[k], by_seed["fixed0.99"],
                                        None) for k in others if k not in above]))
            verdict += other_reading(over_099[worst], f"γ = 0.99 below {label(worst)}",
                                     f"γ = 0.99 above {label(worst)}")
            measured = (f"γ = 0.99 {fmt_interval(fixed['fixed0.99'])}; the lowest of the others, "
                        f"{label(worst)}, {fmt_interval(scores[worst])}; it − γ = 0.99: "
                        f"{reading(over_099[worst])}")
            brief = (f"{label(worst)} (the next lowest) − γ = 0.99: "
                     f"{short_reading(over_099[worst])}")
            rows.append(dict(claim="γ = 0.99 is worst", task=NAMES[task],
                             measured=measured, verdict=verdict, brief=brief))
        floor = floors.get(task)
        if floor and not learners(by_seed, floor):
            rows[first_row:] = no_setting_learns(rows[first_row:], floor)
    return rows, skipped
