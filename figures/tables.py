"""The tables of tables.md (each a markdown section, returned as text) and their copies in
README.md and docs/: the paper's Tables 2-4 beside ours, the eval scores, when runs took off, the
coin-flip test, the order of Eq. 12's moves, the meeting point against c, the eval score against
the meeting point, SAC's δ, what the grids cost and what made their runs. The claims table is in
claims.py.
"""

import collections
import json
import math
import re

import numpy as np

from logs import (REFERENCES, adaptive_runs, made_by, read_csv,  # this folder, as below
                  timed_processes, was_resumed)
from stats import (EVAL_LAST, LAST_FRACTION, NULL_DRAWS, STARTED, TOOK_OFF, best_mean,
                   bootstrap_ci, compare, eval_score, eval_score_before, eval_scores,
                   eval_scores_by_seed, interval_sign, last_rise, seeds_for_precision,
                   slope_interval, t_interval, take_off_step, training_score)
from tasks import PAPER, TASKS, label, seed_count, setting_order


def summarize(values):
    """'mean [95% bootstrap CI]' over seeds, or the one seed's value."""
    values = np.asarray(values, float)
    if len(values) < 2:
        return f"{values.mean():.4g}"
    low, high = bootstrap_ci(values)
    return f"{values.mean():.4g} [{low:.4g}, {high:.4g}]"


def per_seed(values):
    """'v1, v2, ...' to 4 significant digits."""
    return ", ".join(f"{v:.4g}" for v in values)


def fmt_interval(values):
    """'mean [t CI]' over seeds, or the one seed's value."""
    if len(values) < 2:
        return f"{np.mean(values):.4g}"
    low, high = t_interval(values)
    return f"{np.mean(values):.4g} [{low:.4g}, {high:.4g}]"


def reading(comparison):
    """A comparison's (stats.compare) two readings, the one its verdict uses first: "paired −1.9
    [−9.7, +5.9] (t; bootstrap [...]), r = 0.81 [...], 5 shared seeds (used); unpaired ..."."""
    c = comparison
    unpaired = (f"unpaired {c['diff']:+.3g} [{c['welch'][0]:+.3g}, {c['welch'][1]:+.3g}] (Welch; "
                f"bootstrap [{c['boot'][0]:+.3g}, {c['boot'][1]:+.3g}])")
    if c["paired_diff"] is None:
        return unpaired + " (used; fewer than 2 shared seeds to pair)"
    paired = (f"paired {c['paired_diff']:+.3g} [{c['paired_t'][0]:+.3g}, {c['paired_t'][1]:+.3g}] "
              f"(t; bootstrap [{c['paired_boot'][0]:+.3g}, {c['paired_boot'][1]:+.3g}]), "
              f"r = {c['r']:.2f} [{c['r_interval'][0]:+.2f}, {c['r_interval'][1]:+.2f}], "
              f"{len(c['shared'])} shared seeds")
    if c["uses"] == "paired":
        return f"{paired} (used); {unpaired}"
    return f"{unpaired} (used); {paired}"


def other_reading(comparison, higher, lower):
    """'' where the reading a verdict does not use agrees with it, else what that reading says,
    ' (the paired reading: not resolved)'; higher, lower: what +1 and -1 say ('adaptive above
    γ = 0.7')."""
    other = comparison["other_sign"]
    if other is None or other == comparison["sign"]:
        return ""
    name = "unpaired"
    if comparison["uses"] == "unpaired":
        name = "paired"
    said = {1: f"resolved, {higher}", -1: f"resolved, {lower}", 0: "not resolved"}[other]
    return f" (the {name} reading: {said})"


def training_table(task, runs, finals, counts, critics):
    """A task's training table (the paper's Table 2, 3 or 4) over `runs`; counts: each row's seed
    count as drawn_runs gives it."""
    lines = [f"### {TASKS[task][3]}", ""]
    if critics:
        named = {t: [label(k) for k in sorted(runs, key=setting_order)
                     if t in critics.get(k, set())] for t in ("td", "mc")}
        td = "Eq. 17's one-step target r + γ_i V(s') (td, ppo_adg.py's default)"
        mc = ("the T-step return G_t(γ_i) (mc, `--critic-target mc`, the default of the earlier "
              "code)")
        if not named["mc"] or not named["td"]:
            lines += ["Critic targets, from each run's args.json: every row "
                      f"{td if named['td'] else mc}.", ""]
        else:
            lines += [f"Critic targets, from each run's args.json: {td} for "
                      f"{', '.join(named['td'])}; {mc} for {', '.join(named['mc'])}.", ""]
    if task == "arm_episodic":
        lines += ["Final success ratio: goals reached in each run's last 100 episodes. "
                  "Mean [95% bootstrap CI over seeds], then each seed.", "",
                  "| setting | success ratio | per seed | final γ1 | paper: success | "
                  "paper: γ1 |",
                  "|---|---|---|---|---|---|"]
    else:
        what = ("lines cleared in one game" if task == "tetris"
                else "paths completed in one episode")
        lines += [f"Maximum: the most {what}, over all of training. Average: mean over each run's "
                  f"last {LAST_FRACTION:.0%} of episodes. Mean [95% bootstrap CI over seeds], then "
                  "each seed.", "",
                  "| setting | maximum | average | per seed (max / avg) | final γ1 | paper: max | "
                  "paper: avg | paper: γ1 |",
                  "|---|---|---|---|---|---|---|---|"]
    for setting in sorted(runs, key=setting_order):
        seeds = sorted(runs[setting])
        g1 = [finals[setting][s] for s in seeds]
        paper = PAPER[task].get("adaptive" if setting.startswith("adaptive") else setting)
        if task == "arm_episodic":
            success = [training_score(task, runs[setting][s][0]) for s in seeds]
            ours = f"{summarize(success)} | {per_seed(success)} | {per_seed(g1)}"
        else:
            key = "lines" if task == "tetris" else "paths"
            ep = [runs[setting][s][0] for s in seeds]
            maxima = [e.get(key + "_max", e[key]).max() for e in ep]
            averages = [training_score(task, e) for e in ep]
            ours = (f"{summarize(maxima)} | {summarize(averages)} | "
                    f"{' ; '.join(f'{a:.4g} / {b:.4g}' for a, b in zip(maxima, averages))} | "
                    f"{per_seed(g1)}")
        theirs = (" | ".join(str(v) for v in paper) if paper
                  else " | ".join("–" for _ in PAPER[task]["adaptive"]))
        lines.append(f"| {label(setting)} ({counts[setting]}) | {ours} | {theirs} |")
    return "\n".join(lines) + "\n"


def eval_table(task, evals, shares=(), left_out=0, episodes=None, cap=None, references=None,
               training_cut=None):
    """The task's eval scores per setting (finished runs): mean [95% t CI over seeds], the CI
    half-width as a share of the mean (and the seeds that would bring it to 20% where it is more),
    each seed; the reference controllers on the same episodes (references: {label: {seed:
    score}}); then adaptive minus the best fixed gamma with its Welch and bootstrap CIs.
    training_cut: the runs' --max-episode-steps (None: the env's own time limit)."""
    if training_cut:
        training = f"training episodes cut at {training_cut:,} steps, bootstrapped at the cut"
    else:
        training = "training episodes run to the env's time limit"
    what = {"tetris": "greedy lines per game (the most probable placement",
            "arm_episodic": "success ratio of the deterministic policy (the tanh of the mean "
                            "action",
            "arm_continuing": "paths per episode of the deterministic policy (episodes cut at "
                              + (f"{cap:,} steps; {training}" if cap else "a cap")}[task]
    what += f"; {episodes} episodes per evaluation)" if episodes else ")"
    lines = [f"Evaluation: {what}, averaged over the evaluations in each finished run's last "
             f"{EVAL_LAST:.0%} of env steps. Mean [95% Student t CI over seeds]; ± is the CI's "
             "half-width as a share of the mean, with the fewest seeds that would bring it to 20% "
             "(t_{n−1} sd / √n, from these seeds' spread) where it is above. "
             f"Started: the seeds scoring at least {STARTED:.0%} of the best setting's mean (the "
             "pilot's rule for a run that has started to learn). Rise: the change of the seeds' "
             "mean score over the runs' last 20% of steps, (S(B) − S(0.8 B)) / S(B), where S(B) "
             "is the score had the runs stopped at B; under 10% is the pilot's \"flat\".",
             "", "| setting | eval score | ± | started | rise over the last 20% | per seed |",
             "|---|---|---|---|---|---|"]
    if left_out:
        lines[0] += f" {left_out} unfinished run{'s' if left_out > 1 else ''} left out."
    if len(shares):
        lines[0] += (" Not training (evaluations, start-up, steps redone after a resume): "
                     f"{np.median(shares):.1%} of a run's process CPU, median over {len(shares)} "
                     f"runs, at most {np.max(shares):.1%} (grid.py's process_cpu.csv against "
                     "evals.csv's train_cpu_s).")
    scores = eval_scores(evals)
    top = best_mean(scores)
    for setting in sorted(evals, key=setting_order):
        values = np.asarray(scores[setting])
        spread = "–"
        if len(values) > 1 and values.mean() <= 0:
            spread = "– (mean 0)"
        elif len(values) > 1:
            low, high = t_interval(values)
            share = (high - low) / 2 / values.mean()
            spread = f"{share:.0%}" + (f" (20% needs {seeds_for_precision(values)} seeds)"
                                       if share > 0.2 else "")
        started = (f"{int((values >= STARTED * top).sum())} of {len(values)}" if top > 0
                   else "–")
        rise = last_rise(evals[setting])
        rise = None if rise is None else rise if abs(rise) >= 0.005 else 0.0  # no "-0%"
        lines.append(f"| {label(setting)} ({seed_count(len(values))}) | {fmt_interval(values)} | "
                     f"{spread} | {started} | {'–' if rise is None else f'{rise:+.0%}'} | "
                     f"{per_seed(values)} |")
    seeds = set()
    for by_seed in evals.values():
        seeds.update(by_seed)
    for name, by_seed in (references or {}).items():  # on the finished runs' seeds
        values = np.array([by_seed[seed] for seed in sorted(seeds) if seed in by_seed])
        if len(values):
            lines.append(f"| {name} ({seed_count(len(values))}) | {fmt_interval(values)} | – | "
                         f"– | – | {per_seed(values)} |")
    fixed = [k for k in scores if k.startswith("fixed")]
    adaptive = next((k for k in ("adaptive", "adaptive_td") if k in scores), None)
    if (fixed and adaptive
            and min(len(scores[adaptive]), *(len(scores[k]) for k in fixed)) > 1):
        best = max(fixed, key=lambda k: np.mean(scores[k]))
        by_seed = eval_scores_by_seed(evals)
        comparison = compare(by_seed[adaptive], by_seed[best])
        verdict = {1: "adaptive higher", -1: "adaptive lower",
                   0: "no difference resolved"}[comparison["sign"]]
        lines += ["", f"Adaptive − the fixed γ with the best mean ({label(best)}): "
                  f"{reading(comparison)}: **{verdict}** (resolved only where both 95% CIs of "
                  "the reading used exclude 0; the rule that picks it: the claims table)."]
    return "\n".join(lines) + "\n"


def episode_ends_table(ends, cap, training=None):
    """How the evaluation episodes end, per setting and reference controller (logs.episode_ends):
    the share that ended in a collision, the share that ran to the step cap, and the paths per
    1,000 steps played; with `training` (logs.training_ends), the same two of the training
    episodes beside them."""
    lines = [f"How the evaluation episodes end: every finished run's episodes in the eval score's "
             f"window (the last {EVAL_LAST:.0%} of its env steps), all seeds together, and the "
             "reference controllers' episodes. An episode ends at a collision or at the "
             f"{cap:,}-step cap; paths per 1,000 steps counts the goals reached over the steps "
             "played."]
    head = "| setting | episodes | ended in a collision | ran to the cap | paths per 1,000 steps |"
    rule = "|---|---|---|---|---|"
    if training:
        lines[0] += (f" Training: the same runs' last {LAST_FRACTION:.0%} of training episodes "
                     "(sampled actions, cut at the training limit), their share ended in a "
                     "collision and their paths per 1,000 steps.")
        head += " training: ended in a collision | training: paths per 1,000 steps |"
        rule += "---|---|"
    lines += ["", head, rule]
    learners = sorted((k for k in ends if k not in REFERENCES.values()), key=setting_order)
    references = [k for k in REFERENCES.values() if k in ends]
    for name in learners + references:
        episodes, collided, capped, steps, paths = ends[name]
        shown = label(name) if name in learners else name
        row = (f"| {shown} | {episodes} | {collided / episodes:.0%} "
               f"| {capped / episodes:.0%} | {1000 * paths / steps:.3g} |")
        if training:
            trained = training.get(name)
            if trained is None:
                row += " – | – |"
            else:
                train_episodes, train_collided, train_steps, train_paths = trained
                row += (f" {train_collided / train_episodes:.0%} "
                        f"| {1000 * train_paths / train_steps:.3g} |")
        lines.append(row)
    return "\n".join(lines) + "\n"


def take_off_table(evals, threshold, floor=None):
    """Per finished run: when it took off (its first evaluation at `threshold`, TOOK_OFF of the best
    setting's mean eval score; one evaluation's noise crosses the 5% of "started"), its eval score
    and that score's rise over its last 20% of steps. floor: the straight-line controller's mean
    score on the same episodes, named in the caption where the threshold lies below it."""
    seeds = sorted({seed for by_seed in evals.values() for seed in by_seed})
    caption = ("When each run took off: the env step of its first evaluation scoring at least "
               f"{TOOK_OFF:.0%} of the best setting's mean ({threshold:.3g}; – if none did), then "
               "its eval score and, in brackets, that score's rise over the run's last 20% of "
               "steps, (S(B) − S(0.8 B)) / S(B).")
    if floor is not None and threshold < floor:
        caption += (f" The straight line, blind to obstacles, scores {floor:.3g} on the same "
                    "episodes, above that threshold: a run that takes off here need not plan.")
    lines = [caption, "",
             "| setting | " + " | ".join(f"seed {seed}" for seed in seeds) + " |",
             "|---|" + "---|" * len(seeds)]
    for setting in sorted(evals, key=setting_order):
        cells = []
        for seed in seeds:
            if seed not in evals[setting]:
                cells.append("")
                continue
            steps, means = evals[setting][seed]
            start, now, before = (take_off_step(steps, means, threshold), eval_score(steps, means),
                                  eval_score_before(steps, means))
            rise = f" ({(now - before) / now:+.0%})" if before is not None and now > 0 else ""
            cells.append(f"{'–' if start is None else f'{start:,.0f}'}: {now:.3g}{rise}")
        lines.append(f"| {label(setting)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def coin_flip_table(groups, which=""):
    """A row per adaptive run of `groups` (stats.coin_flip_groups): is its meeting point a coin
    flip?"""
    lines = [f"### Is the meeting point a coin flip?{which}", "",
             "Per adaptive run: the two-critic updates (PPO) or adaptation intervals (SAC), the "
             "share of them with mean A(γ1) < mean A(γ2) (γ1 moves up) and its two-sided "
             "binomial p-value against 1/2, the meeting γ1 and the env step it met at (with its "
             f"share of the run's budget), and where it falls among {NULL_DRAWS:,} meeting points "
             "of Eq. 12 replayed with the run's own σ sequence and c but fair-coin signs (null "
             "mean and 95% range).", "",
             "| runs | seed | c | two-critic updates | share A(γ1) < A(γ2) | p (binomial) | "
             "meeting γ1 | met at env step (share of the run) | null: mean [2.5%, 97.5%] | "
             "percentile |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for title, _, rows in groups:
        for r in sorted(rows, key=lambda r: (r["c"], r["seed"])):
            meeting = f"{r['meeting']:.4f}" if r["meeting"] == r["meeting"] else "not met"
            null, where = "–", "–"
            if r["null"] is not None:
                lo, hi = np.percentile(r["null"], [2.5, 97.5])
                null, where = (f"{r['null'].mean():.3f} [{lo:.3f}, {hi:.3f}]",
                               f"{r['percentile']:.0f}")
            when = ("–" if r["met_step"] is None else f"{r['met_step']:,}"
                    if r["met_share"] is None
                    else f"{r['met_step']:,} ({100 * r['met_share']:.1f}%)")
            lines.append(f"| {title} | {r['seed']} | {r['c']:g} | {r['n']} | {r['share']:.2f} | "
                         f"{r['p']:.2g} | {meeting} | {when} | {null} | {where} |")
    return "\n".join(lines) + "\n"


def move_order_table(groups, which=""):
    """A row per adaptive run of `groups` (stats.move_order_groups): when each discount moved; ''
    if there is none."""
    lines = [f"### When does each discount move?{which}", "",
             "Per adaptive run, over the two-critic updates (PPO) or adaptation intervals (SAC) in "
             "which Eq. 12 moved a discount. γ2 moves, γ1 moves: how many of each. Lead: the γ2 "
             "moves before γ1's first, and γ2 after them; p (lead): the chance of a lead that "
             "long if the moves came in random order (the coin-flip null, given the counts). "
             "Order: the share of (γ2 move, γ1 move) pairs in which the γ1 move is the later, "
             "0.5 when they are interleaved at random and 1 when every γ2 move comes first, with "
             f"its two-sided permutation p-value ({NULL_DRAWS:,} random placements). Then the mean "
             "A(γ1), A(γ2) over each kind of move. For PPO (GAE, λ = 1 here) a batch's mean "
             "advantage is its critic's mean error against the T-step return bootstrapped from its "
             "own V(s_T): negative when the critic over-estimates, positive when it lags; returns "
             "scale with 1/(1−γ), so A(γ2) is larger in size either way. For SAC, Eq. 22's "
             "A(γ_i) = Q_i(s, a) − α log π(a|s) − V_i(s) on replayed (s, a). Meeting γ1 is "
             "in the coin-flip table.",
             "",
             "| runs | seed | c | γ2 moves | γ1 moves | lead: moves, γ2 after | p (lead) | "
             "order | p (order) | A(γ1), A(γ2) when γ2 moved | A(γ1), A(γ2) when γ1 moved |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for title, task, rows in groups:
        for r in sorted(rows, key=lambda r: (r["c"], r["seed"])):
            cells = ("– | – | – | – | – | –" if r["lead"] is None else
                     f"{r['lead']}, {r['gamma2_lead']:.4f} | {r['lead_p']:.2g} | "
                     f"{r['order']:.2f} | {r['p']:.2g} | "
                     f"{r['gamma2_moves'][0]:+.3f}, {r['gamma2_moves'][1]:+.3f} | "
                     f"{r['gamma1_moves'][0]:+.3f}, {r['gamma1_moves'][1]:+.3f}")
            lines.append(f"| {title} | {r['seed']} | {r['c']:g} | {r['n2']} | {r['n1']} | "
                         f"{cells} |")
    return "\n".join(lines) + "\n" if len(lines) > 4 else ""


def csweep_table(data):
    """Where and when gamma1 met gamma2 against c, for both critic targets (Tetris, 2 seeds
    each)."""
    found = {}
    for target, folder in (("mc", "ppo_csweep"), ("td", "tetris_csweep")):
        for run in adaptive_runs(data / folder):
            up = run["updates"]
            met = np.flatnonzero(up["gamma1"] == up["gamma2"])
            found.setdefault(run["c"], {}).setdefault(target, []).append(
                (run["seed"], float(up["gamma1"][met[0]]) if len(met) else None,
                 int(up["update"][met[0]]) if len(met) else None))
    if not found:
        return ""
    lines = ["### The meeting point against c (Tetris, adaptive, seeds 1 and 2)", "",
             "T-step critics (mc): `figures/data/ppo_csweep/` (600k placements; 1.5M for c = "
             "0.001). Eq. 17 critics (td): grid `tetris_csweep` (1.5M). Meeting γ1 per seed (met "
             "at update).", "",
             "| c | mc: meeting γ1 | td: meeting γ1 |", "|---|---|---|"]
    for c in sorted(found):
        cells = []
        for target in ("mc", "td"):
            runs = sorted(found[c].get(target, []))
            cells.append(" ; ".join(f"{g:.4f} ({u})" if g is not None else "not met"
                                    for _, g, u in runs) or "–")
        lines.append(f"| {c:g} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def delta_table(folder):
    """sigma (Eq. 13) from each delta that figures/sac_delta_probe.py logs, per arm task."""
    names = {"v_interval": "V_ψ1's TD error, mean over the interval's 100 batches (sac_adg.py)",
             "v_single": "V_ψ1's TD error, one batch of 128",
             "q_single": "Q_θ1's TD error, one batch (before)"}
    lines = ["### Which δ for SAC's σ (Eq. 13)?", "",
             "σ_t = 1 + |δ_{t−1} − δ_t| / δ_t from three measures of δ logged side by "
             "side in one run per arm task (`figures/sac_delta_probe.py`, seed 1, 60k steps, "
             "adaptive). Every adaptation interval of the run.", "",
             "| task | δ | intervals | σ median | σ 90th pct | σ max | "
             "mean step c/σ, in units of c |",
             "|---|---|---|---|---|---|---|"]
    for run in (sorted(p for p in folder.iterdir() if (p / "deltas.csv").exists())
                if folder.is_dir() else []):
        deltas = read_csv(run / "deltas.csv")
        for key, name in names.items():
            d = deltas[key]
            sigma = 1 + np.abs(d[:-1] - d[1:]) / np.maximum(d[1:], 1e-8)
            lines.append(f"| {run.name} | {name} | {len(sigma)} | {np.median(sigma):.2f} | "
                         f"{np.percentile(sigma, 90):.2f} | {sigma.max():.1f} | "
                         f"{np.mean(1 / sigma):.2f} |")
    return "\n".join(lines) + "\n" if len(lines) > 6 else ""


def evaluated_runs(folder):
    """A grid's runs that logged an evaluation (the runs its cost and provenance tables count)."""
    if not folder.is_dir():
        return []
    runs = sorted(p for p in folder.iterdir() if (p / "evals.csv").exists())
    return [run for run in runs if read_csv(run / "evals.csv")]  # not one with no evaluation yet


def cost_table(data):
    """What each grid's runs cost on the machine that ran them: training CPU per run (evals.csv's
    last train_cpu_s), and where grid.py timed the processes (process_cpu.csv), their CPU in all."""
    lines = ["### What the grids cost", "",
             "Training CPU: each run's last train_cpu_s in evals.csv (evaluations excluded). "
             "Process CPU: grid.py's process_cpu.csv, a row per process (start-up, evaluations "
             "and checkpoints included), for the runs it timed.", "",
             "| grid | runs (finished) | budget | training CPU-min per finished run, median [min, "
             "max] | training core-hours, all runs (finished or not) | process core-hours (runs timed) |",
             "|---|---|---|---|---|---|"]
    for task in TASKS:
        runs = evaluated_runs(data / task)
        if not runs:
            continue
        train = np.array([read_csv(r / "evals.csv")["train_cpu_s"][-1] / 60 for r in runs])
        done = np.array([(r / "final.json").exists() for r in runs])
        timed = [processes["cpu_s"].sum() / 3600 for processes in map(timed_processes, runs)
                 if processes]
        budgets = sorted({json.loads((r / "args.json").read_text())["total_steps"] for r in runs})
        per_run = (f"{np.median(train[done]):.1f} [{train[done].min():.1f}, "
                   f"{train[done].max():.1f}]"
                   if done.any() else "–")  # a cut-off run's CPU so far is not a run's cost
        timed_cell = f"{sum(timed):.1f} ({len(timed)})" if timed else "–"
        lines.append(f"| {task} | {len(runs)} ({done.sum()}) | "
                     f"{', '.join(f'{b:,}' for b in budgets)} | "
                     f"{per_run} | {train.sum() / 60:.1f} | {timed_cell} |")
    return "\n".join(lines) + "\n" if len(lines) > 6 else ""


NOT_RECORDED = "not recorded"  # a run made before run_folder.py wrote made_by.json


def revision_label(session):
    """A made_by.json session's code revision: the commit's first 7 digits, and whether tracked
    files had changed from it; 'unknown' (no git checkout) or 'not recorded' as they are."""
    commit = session["commit"]
    if commit in ("unknown", NOT_RECORDED):
        return commit
    changed = session["tree_changed"]
    if changed is True:
        return f"{commit[:7]} with uncommitted changes"
    if changed is False:
        return commit[:7]
    return f"{commit[:7]} (changes unknown)"


def counted(labels):
    """'a (3), b (1)' from a Counter: the most runs first, ties by name."""
    ordered = sorted(labels.items(), key=lambda item: (-item[1], item[0]))
    return ", ".join(f"{name} ({count})" for name, count in ordered)


def provenance_table(data):
    """Which code revisions and CPUs each grid's runs came from (their made_by.json), and how
    many were resumed: exact numbers hold on the CPU family they were made on."""
    lines = ["### What made the grids' runs", "",
             "From each run's made_by.json (run_folder.py): the code revision (commit) and the CPU "
             "of every process that ran it, a run counted once under each; runs made before it "
             f"existed: {NOT_RECORDED}. Float kernels differ between CPU families, so a run "
             "drifts from its first update on another machine: compare logs on one machine "
             "(benchmarks/same_logs.py). Resumed: runs a later process continued from a "
             "checkpoint (made_by.json, or without one, a process in grid.py's process_cpu.csv "
             "that started after step 0).", "",
             "| grid | runs | code revisions (runs) | CPUs (runs) | resumed |",
             "|---|---|---|---|---|"]
    for task in TASKS:
        runs = evaluated_runs(data / task)
        if not runs:
            continue
        revisions = collections.Counter()
        cpus = collections.Counter()
        for run in runs:
            record = made_by(run)
            if record is None:
                sessions = [{"commit": NOT_RECORDED, "cpu": NOT_RECORDED}]
            else:
                sessions = record["sessions"]
            revisions.update({revision_label(session) for session in sessions})
            # the kernels' instruction set where recorded: one model name can hide two of them
            cpus.update({session["cpu"] + (f" ({session['cpu_kernels']})"
                                           if "cpu_kernels" in session else "")
                         for session in sessions})
        resumed = sum(was_resumed(run) for run in runs)
        lines.append(f"| {task} | {len(runs)} | {counted(revisions)} | {counted(cpus)} | "
                     f"{resumed} |")
    return "\n".join(lines) + "\n" if len(lines) > 6 else ""


# a block of README.md or docs/*.md that make_figures.py --readme refreshes: its head (naming the
# file and section), the stale copy, its tail
COPY = re.compile(r'(<!-- copied by make_figures\.py --readme from (\S+), "([^"]+)" -->\n)'
                  r'(.*?)(<!-- end of copy -->)', re.S)


def markdown_section(text, heading):
    """The lines under the heading named `heading` (any level), up to the next heading; None if
    absent."""
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines)
              if line.lstrip("#").strip() == heading and line.startswith("#")]
    if not starts:
        return None
    body = []
    for line in lines[starts[0] + 1:]:
        if line.startswith("#"):
            break
        body.append(line)
    return "\n".join(body).strip("\n") + "\n"


def documents(root):
    """The files that hold marked copies: README.md and docs/*.md under `root` (the repository)."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


def sync_readme(text, root):
    """`text` with every marked block replaced by the section it names, read from the file under
    `root` (the repository): the README's tables are then the script's, word for word. Raises
    ValueError naming a block whose file or section is missing."""
    def copy(match):
        head, path, heading, _, tail = match.groups()
        source = root / path
        section = markdown_section(source.read_text(), heading) if source.exists() else None
        if section is None:
            raise ValueError(f'README block from {path}, "{heading}": no such section')
        return head + section + tail
    return COPY.sub(copy, text)


def meeting_table(results):
    """Each finished adaptive seed's meeting γ1 and eval score per task, and the least-squares
    slope of score on γ1 over the seeds with its t and bootstrap CIs (stats.slope_interval):
    '' if no task has 2 adaptive seeds."""
    lines = ["### Where γ1 meets and how adaptive does", "",
             "Each finished adaptive run's final γ1 (where γ1 met γ2, or where it stood at the "
             "end) and its eval score; the slope is the least-squares fit of eval score on γ1 "
             "over the seeds, given per +0.01 of γ1 with its 95% t CI (n − 2 degrees of freedom) "
             "and bootstrap CI over seeds. The relation is resolved where both CIs exclude 0. "
             "Figure: fig_meeting_score.png.", ""]
    names = {"tetris": "Tetris", "arm_episodic": "episodic arm", "arm_continuing": "continuing arm"}
    found = False
    for task, result in results.items():
        if not result or len(result[0].get("adaptive", {})) < 2:
            continue
        found = True
        scores, finals = result
        seeds = sorted(scores["adaptive"])
        met = [finals["adaptive"][seed] for seed in seeds]
        score = [scores["adaptive"][seed] for seed in seeds]
        order = np.argsort(met)
        lines += [f"**{names[task]}** ({seed_count(len(seeds))}):", "",
                  "| seed | final γ1 | eval score |", "|---|---|---|"]
        lines += [f"| {seeds[i]} | {met[i]:.4f} | {score[i]:.4g} |" for i in order]
        slope, _, t_ci, boot, r = slope_interval(met, score)
        if math.isnan(slope):
            lines += ["", "Every seed met at the same γ1: no slope.", ""]
            continue
        if t_ci is None:
            lines += ["", f"Slope {slope / 100:+.4g} per +0.01 of γ1 (2 seeds: no interval).",
                      ""]
            continue
        sign = interval_sign(t_ci, boot)
        verdict = {1: "higher meeting points score higher", -1: "higher meeting points score "
                   "lower", 0: "not resolved"}[sign]
        lines += ["", f"Slope **{slope / 100:+.4g}** per +0.01 of γ1, t CI [{t_ci[0] / 100:+.4g}, "
                  f"{t_ci[1] / 100:+.4g}], bootstrap [{boot[0] / 100:+.4g}, {boot[1] / 100:+.4g}]"
                  f"; r = {r:.2f}: {verdict}.", ""]
    return "\n".join(lines) + "\n" if found else ""
