"""Make the paper's figures and tables from committed run logs (no training here).

    python figures/make_figures.py [--data figures/data] [--out figures]

Reads `DATA/<task>/<run>/{episodes,updates}.csv[.gz]` for the three tasks (folders `tetris`,
`arm_episodic`, `arm_continuing`; each run's setting and seed come from its `args.json`, so folder
names do not matter) and writes:

- fig02_toy_continuing.png, fig03_toy_uncertain.png: the paper's toy examples, exact formulas;
- fig08_tetris_lines.png, fig12_arm_success.png, fig14_continuing_paths.png: each task's measure
  against training episodes, mean over seeds with a 95% bootstrap band (resampling seeds);
- fig09/13/15_*_gamma.png: gamma against training steps (log axis), every seed thin and the mean bold;
- fig_null_meeting.png: each task's meeting points against a coin-flip replay of Eq. 12;
- fig_move_order.png: Eq. 12's moves in the order they came (gamma2 down or gamma1 up), a strip
  per seed;
- tables.md: Tables 2-4, ours (mean ± 95% CI over seeds, per-seed values) beside the paper's, then
  the coin-flip table, the order of the moves, the meeting point against c, and SAC's delta;
- tetris_search.md, fig_tetris_search.png: the Tetris learner search (figures/tetris_search.py).
A task with no runs is skipped with a note.
"""

import argparse
import contextlib
import csv
import gzip
import json
import math
import re
from pathlib import Path

import matplotlib
import matplotlib.colors
import matplotlib.patches

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import grid  # noqa: E402  (this folder: which arguments make two runs different runs)
import tetris_search  # noqa: E402  (this folder: the Tetris learner search's table and figure)

HERE = Path(__file__).resolve().parent
LAST_FRACTION = 0.1  # "average" rows of Tables 2 and 4 cover each run's last 10% of episodes

# The paper's numbers, to print beside ours (Tables 2-4; keys are our settings).
PAPER = {
    "tetris": {"adaptive": (318, 139.28, 0.7214), "increasing": (37, 29.94, 0.99), "fixed0.99": (49, 25.98, 0.99),
               "fixed0.9": (115, 65.03, 0.9), "fixed0.7": (179, 97.94, 0.7), "fixed0.5": (61, 35.87, 0.5)},
    "arm_episodic": {"adaptive": (0.8846, 0.98), "increasing": (0.8915, 0.98), "fixed0.98": (0.8884, 0.98),
                     "fixed0.8": (0.8222, 0.8), "fixed0.7": (0.7833, 0.7), "fixed0.5": (0.6588, 0.5)},
    "arm_continuing": {"adaptive": (464, 287.77, 0.7591), "increasing": (409, 194.74, 0.99),
                       "fixed0.99": (256, 155.76, 0.99), "fixed0.9": (351, 212.87, 0.90),
                       "fixed0.75": (421, 231.86, 0.75), "fixed0.5": (388, 189.09, 0.5)},
}
TASKS = {  # task: (figure of the measure, y label, figure of gamma, paper's table)
    "tetris": ("fig08_tetris_lines.png", "lines per game", "fig09_tetris_gamma.png", "Table 2 (Tetris)"),
    "arm_episodic": ("fig12_arm_success.png", "success ratio (last 100 episodes)", "fig13_arm_gamma.png",
                     "Table 3 (episodic arm)"),
    "arm_continuing": ("fig14_continuing_paths.png", "paths per episode", "fig15_continuing_gamma.png",
                       "Table 4 (continuing arm)"),
}


# ---- the toy examples of section 3.2 -----------------------------------------------------------
def q_every_k(gamma, reward, k):
    """Return of a reward every k steps, the first k steps ahead: sum_j gamma^(jk-1) reward."""
    gamma = np.asarray(gamma, float)
    return reward * gamma ** (k - 1) / (1 - gamma ** k)


def crossover_gamma(lo=0.01, hi=0.99, iters=100):
    """The gamma where pi1 (1 every 2 steps) and pi2 (2 every 3 steps) are worth the same, by
    bisection; the closed form is the root (sqrt(5) - 1) / 2 of gamma^2 + gamma - 1."""
    def diff(g):
        return q_every_k(g, 1, 2) - q_every_k(g, 2, 3)
    for _ in range(iters):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if diff(mid) > 0 else (lo, mid)
    return (lo + hi) / 2


def uncertain_loop(gamma, rewards=(-1.0, 4.0), steps=5):
    """Figure 3's pi1 as a continuing loop: a reward drawn from `rewards` (equally likely) on the
    last of every `steps` steps. Returns (mean, variance) of the return from the loop's start:
    E G = g^(k-1) E r / (1 - g^k), Var G = g^(2(k-1)) Var r / (1 - g^(2k)) (draws independent)."""
    gamma, r = np.asarray(gamma, float), np.asarray(rewards, float)
    mean = gamma ** (steps - 1) * r.mean() / (1 - gamma ** steps)
    var = gamma ** (2 * (steps - 1)) * r.var() / (1 - gamma ** (2 * steps))
    return mean, var


def toy_figures(out):
    g = np.linspace(0.3, 0.99, 300)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(g, q_every_k(g, 1, 2), label=r"$\pi_1$: 1 every 2 steps")
    ax.plot(g, q_every_k(g, 2, 3), label=r"$\pi_2$: 2 every 3 steps")
    gx = crossover_gamma()
    ax.axvline(gx, color="grey", ls=":", label=f"crossover γ = {gx:.4f}")
    ax.set(xlabel="γ", ylabel="Q", yscale="log", title="Figure 2: the optimal policy depends on γ")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig02_toy_continuing.png", dpi=120)
    plt.close(fig)

    g = np.linspace(0.3, 0.95, 300)
    mean1, var1 = uncertain_loop(g)
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
    a.plot(g, mean1, label=r"$\pi_1$: r ∈ {−1, 4} every 5 steps, mean")
    a.fill_between(g, mean1 - np.sqrt(var1), mean1 + np.sqrt(var1), alpha=0.25, label=r"$\pi_1$: ± 1 sd of $G_1$")
    a.plot(g, q_every_k(g, 2, 3), label=r"$\pi_2$: 2 every 3 steps (deterministic)")
    a.set(xlabel="γ", ylabel="return from the loop's start", title="Figure 3: return and its spread")
    a.legend(fontsize=7)
    b.plot(g, var1, label=r"Var$(G_1 - V(s_1))$ = $\sum_k \gamma^{2k}$ Var $\delta_{1+k}$")
    b.axhline(np.var([-1.0, 4.0]), color="grey", ls=":", label="Var of the one TD error at the reward step")
    b.set(xlabel="γ", ylabel="variance", yscale="log", title=r"TD errors reaching $s_1$ ($\pi_1$, exact V)")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig03_toy_uncertain.png", dpi=120)
    plt.close(fig)


# ---- statistics ---------------------------------------------------------------------------------
def bootstrap_ci(values, n_boot=2000, level=0.95, seed=0):
    """Percentile bootstrap CI of the mean over the first axis (the seeds): resample seeds with
    replacement. `values` (S,) or (S, L); returns (low, high) of shape () or (L,)."""
    values = np.asarray(values, float)
    idx = np.random.default_rng(seed).integers(0, len(values), (n_boot, len(values)))
    means = values[idx].mean(axis=1)
    return tuple(np.percentile(means, [50 * (1 - level), 50 * (1 + level)], axis=0))


def trailing_mean(y, window):
    """Mean of the last `window` values at every point (fewer at the start)."""
    c = np.concatenate([[0.0], np.cumsum(y, dtype=float)])
    n = np.arange(1, len(y) + 1)
    lo = np.maximum(0, n - window)
    return (c[n] - c[lo]) / (n - lo)


# ---- reading runs -------------------------------------------------------------------------------
def read_csv(path):
    """Columns of a CSV (or .csv.gz) as float arrays; empty cells are NaN, True/False (evals.csv's
    capped) 1/0."""
    with (gzip.open(path, "rt") if path.suffix == ".gz" else open(path)) as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    value = {"": np.nan, None: np.nan, "True": 1.0, "False": 0.0}
    return {k: np.array([value[r[k]] if r[k] in value else float(r[k]) for r in rows]) for k in rows[0]}


def read_training(run):
    """A run's training episodes as columns plus `weight`: from episodes.csv[.gz], one row per
    episode (weight 1); from a compact run's train.csv (figures/compact.py), one row per block of
    10 updates that ended a game, each measure the block's mean (`<m>_max` its max), weight its
    games. None if the run has neither."""
    for name in ("episodes.csv", "episodes.csv.gz"):
        if (run / name).exists():
            episodes = read_csv(run / name)
            return dict(episodes, weight=np.ones(len(episodes["global_step"]))) if episodes else None
    if not (run / "train.csv").exists():
        return None
    blocks = read_csv(run / "train.csv")
    played = blocks["games"] > 0
    columns = dict(global_step=blocks["global_step"][played], weight=blocks["games"][played])
    for key in blocks:
        if key.endswith("_mean") and key[:-5] + "_max" in blocks:  # an episode measure (adv1_mean is not)
            columns[key[:-5]] = blocks[key][played]
            columns[key[:-5] + "_max"] = blocks[key[:-5] + "_max"][played]
    return columns


def load_task(folder):
    """({setting: {seed: (episodes, updates)}}, {setting: seeds without final.json}, {setting: critic
    targets of its ppo_adg.py runs, from args.json: none there before issue 11, i.e. 'mc'}) for every
    run folder under `folder`; episodes as read_training gives them."""
    runs, unfinished, critics, made_with = {}, {}, {}, {}
    for run in sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []:
        updates = next((run / n for n in ("updates.csv", "updates.csv.gz") if (run / n).exists()), None)
        if (run / "args.json").exists() and updates:
            run_args = json.loads((run / "args.json").read_text())
            setting, seed = run_setting(run_args)
            check_same_runs(folder.name, setting, made_with.setdefault(setting, run_args), run_args)
            if "num_minibatches" in run_args:  # a ppo_adg.py run
                critics.setdefault(setting, set()).add(run_args.get("critic_target", "mc"))
            episodes, updates = read_training(run), read_csv(updates)
            if episodes and updates:
                runs.setdefault(setting, {})[seed] = (episodes, updates)
                unfinished.setdefault(setting, set())
                if not (run / "final.json").exists():
                    unfinished[setting].add(seed)
    return runs, unfinished, critics


SEED_ONLY = ["seed"] + [k for k in grid.FREE if k != "total_steps"]  # what seeds of one setting may differ in


def check_same_runs(task, setting, first, other):
    """Stop with one line if two seeds of one setting ran with other arguments (a budget, a flag) or
    another version of the agent (other argument names): their curves would not be one setting's."""
    changed = grid.differences(first, other, free=SEED_ONLY)
    if changed == ["version"]:
        raise SystemExit(f"make_figures.py: error: {task}, {label(setting)}: seeds {first['seed']} and "
                         f"{other['seed']} ran with different versions of the agent; rerun or move one away")
    if changed:
        raise SystemExit(f"make_figures.py: error: {task}, {label(setting)}: seeds {first['seed']} and "
                         f"{other['seed']} ran with different {', '.join(changed)}; rerun or move one away")


def run_setting(args):
    """(setting, seed) of a run from its args.json: setting 'adaptive', 'increasing' or 'fixed<gamma>'."""
    gamma = args["gamma"]
    return (gamma if gamma in ("adaptive", "increasing") else f"fixed{float(gamma)!r}"), int(args["seed"])


def setting_order(setting):
    order = {"adaptive_td": (0, 0), "adaptive": (0, 1), "adaptive_mc": (0, 1), "increasing": (1, 0)}
    return order.get(setting) or (2, -float(setting[5:]))


def label(setting):
    if setting in ("adaptive_td", "adaptive_mc"):
        return "adaptive, Eq. 17 critics" if setting == "adaptive_td" else "adaptive, T-step critics"
    return setting if not setting.startswith("fixed") else f"γ = {setting[5:]}"


FIXED_COLORS = ["tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:cyan", "tab:olive", "tab:pink", "tab:gray"]


def color(setting, settings=()):
    """One colour per setting: adaptive red (orange with Eq. 17 critics beside T-step ones), increasing
    black, and the fixed γ of `settings` (the task's) in distinct colours, in order of γ, so that
    neighbouring γ never share a hue."""
    if setting.startswith("adaptive"):
        return "tab:orange" if setting == "adaptive_td" else "tab:red"
    if setting == "increasing":
        return "black"
    fixed = sorted({s for s in settings if s.startswith("fixed")} | {setting}, key=lambda s: float(s[5:]))
    return FIXED_COLORS[fixed.index(setting) % len(FIXED_COLORS)]


def seed_count(n):
    return f"{n} seed{'s' if n > 1 else ''}"


def figure_title(file_name, task, what):
    """'Figure 8 (Tetris): what', the number from the file name, the task from its table's title."""
    return f"Figure {int(file_name[3:5])} ({TASKS[task][3].split(' (')[1].rstrip(')')}): {what}"


def measure(task, episodes):
    """The task's per-episode measure, as plotted in Fig. 8 / 12 / 14 (a compact run's: per block)."""
    if task == "tetris":
        return episodes["lines"]
    if task == "arm_episodic":
        if (episodes["weight"] != 1).any():
            raise ValueError("the episodic arm's success ratio needs every episode (its runs are not compacted)")
        return trailing_mean(episodes["goal_reached"], 100)
    return episodes["paths"]


def weighted_tail_mean(values, weights, fraction):
    """Mean over the last `fraction` of the episodes (a compact run: of its games, in whole blocks)."""
    after = np.cumsum(weights[::-1])[::-1] - weights  # episodes after each row's
    tail = after < fraction * weights.sum()
    return float(np.average(values[tail], weights=weights[tail]))


STEP_BINS = 40  # the step axis of Figures 8, 12, 14: each seed's episodes averaged in 40 equal bins of steps


def binned_by_step(steps, values, edges, weights=None):
    """Mean of the episodes that ended in each bin [edges[i], edges[i + 1]) of env steps (weighted:
    a compact run's blocks count their games); a bin with none carries the bin before it (NaN
    before the first episode)."""
    weights = np.ones(len(values)) if weights is None else weights
    which = np.searchsorted(edges, steps, side="right") - 1
    means = np.full(len(edges) - 1, np.nan)
    for b in range(len(edges) - 1):
        inside = which == b
        means[b] = np.average(values[inside], weights=weights[inside]) if inside.any() else (means[b - 1] if b else np.nan)
    return means


def drawn_runs(by_setting, unfinished):
    """What the figures and training tables show of {setting: {seed: ...}}: each setting's finished seeds,
    as the eval scores use (a running seed would end its curve early, or hold its last value to the end,
    and pull a table's mean towards its shorter run), or its runs so far if none has finished; and each
    setting's seed count for legends and rows, naming what it left out."""
    drawn, counts = {}, {}
    for setting, by_seed in by_setting.items():
        running = set(unfinished.get(setting, ())) & set(by_seed)
        done = {seed: run for seed, run in by_seed.items() if seed not in running}
        if done:
            drawn[setting] = done
            counts[setting] = seed_count(len(done)) + (f"; {len(running)} unfinished left out" if running else "")
        else:
            drawn[setting], counts[setting] = by_seed, seed_count(len(by_seed)) + ", unfinished"
    return drawn, counts


def curve_figure(task, runs, out, counts, episode_axis=False):
    """The task's measure against env steps (default): every seed binned on one step grid up to the
    setting's longest run, mean over seeds with a 95% bootstrap band, no seed cut short. With
    episode_axis, the paper's axis: each seed's curve against its own episode count, thin. counts:
    the legend's seed count per setting, as drawn_runs gives it."""
    fig, ax = plt.subplots(figsize=(8.5, 4))
    for setting in sorted(runs, key=setting_order):
        c, name = color(setting, runs), f"{label(setting)} ({counts[setting]})"
        if episode_axis:
            for i, (ep, _) in enumerate(runs[setting].values()):
                y = measure(task, ep)
                window = max(1, len(y) // 50) if task != "arm_episodic" else 1
                ax.plot(np.cumsum(ep["weight"]), trailing_mean(y, window), color=c, lw=0.8,
                        label=name if i == 0 else None)
            continue
        last = max(float(up["global_step"][-1]) for _, up in runs[setting].values())
        edges = np.linspace(0, last, STEP_BINS + 1)
        edges[-1] = np.nextafter(last, np.inf)  # the last episode falls in the last bin
        stack = np.stack([binned_by_step(ep["global_step"], measure(task, ep), edges, ep["weight"])
                          for ep, _ in runs[setting].values()])
        x = (edges[:-1] + edges[1:]) / 2
        keep = ~np.isnan(stack).any(axis=0)
        ax.plot(x[keep], stack[:, keep].mean(axis=0), color=c, label=name)
        if len(stack) > 1 and keep.any():
            low, high = bootstrap_ci(stack[:, keep])
            ax.fill_between(x[keep], low, high, color=c, alpha=0.2, lw=0)
    fig_name, ylabel, _, _ = TASKS[task]
    if episode_axis:
        smoothing = ("each seed; trailing mean over 2% of its episodes (of its 10-update blocks if compact)"
                     if task != "arm_episodic" else "each seed")
        ax.set(xlabel="training episodes", ylabel=ylabel, title=figure_title(fig_name, task, smoothing))
    else:
        smoothing = f"mean over seeds, 95% band; each seed's episodes averaged in {STEP_BINS} bins of steps"
        ax.set(xlabel="env steps", ylabel=ylabel, title=figure_title(fig_name, task, smoothing))
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(out / (fig_name.replace(".png", "_episodes.png") if episode_axis else fig_name), dpi=120)
    plt.close(fig)


EVAL_MEASURE = {"tetris": "lines", "arm_episodic": "goal_reached", "arm_continuing": "paths"}


def run_evals(run, task):
    """(global steps, mean of the task's measure over each evaluation's episodes) from a run's evals.csv
    (the agents' greedy evaluations), or None if it has none."""
    rows = read_csv(run / "evals.csv") if (run / "evals.csv").exists() else {}
    if not rows:
        return None
    steps = np.unique(rows["global_step"])
    return steps, np.array([rows[EVAL_MEASURE[task]][rows["global_step"] == s].mean() for s in steps])


def load_evals(folder, task, finished_only=False):
    """{setting: {seed: (global steps, eval means)}} from every run under `folder` with an evals.csv
    (finished_only: with a final.json too)."""
    evals = {}
    for run in sorted(p for p in folder.iterdir() if p.is_dir()) if folder.is_dir() else []:
        usable = (run / "args.json").exists() and (run / "final.json").exists() or not finished_only
        found = run_evals(run, task) if usable and (run / "args.json").exists() else None
        if found:
            setting, seed = run_setting(json.loads((run / "args.json").read_text()))
            evals.setdefault(setting, {})[seed] = found
    return evals


def eval_figure(task, evals, out, counts, cap=None, took_off=None):
    """The task's measure in the greedy evaluations against env steps: each seed thin, the mean over
    seeds bold where every seed has an evaluation at that step (all seeds of a setting share a budget).
    counts: the legend's seed count per setting, as drawn_runs gives it."""
    fig, ax = plt.subplots(figsize=(8.5, 4))
    for setting in sorted(evals, key=setting_order):
        c, seeds = color(setting, evals), list(evals[setting].values())
        for steps, means in seeds:
            ax.plot(steps, means, color=c, lw=0.6, alpha=0.5)
        common = sorted(set.intersection(*[set(s.tolist()) for s, _ in seeds]))
        mean = [np.mean([m[list(s).index(x)] for s, m in seeds]) for x in common]
        ax.plot(common, mean, color=c, lw=2, marker=".", label=f"{label(setting)} ({counts[setting]})")
    end = max(steps[-1] for by_seed in evals.values() for steps, _ in by_seed.values())
    ax.axvspan((1 - EVAL_LAST) * end, end, color="0.9", zorder=0, label=f"eval score: last {EVAL_LAST:.0%} of steps")
    if took_off is not None:  # the take-off table's threshold
        ax.axhline(took_off, color="0.4", lw=0.8, ls="--", label=f"took off: {TOOK_OFF:.0%} of the best mean ({took_off:.3g})")
    name = TASKS[task][0].replace(".png", "_eval.png")
    ylabel = {"tetris": "greedy lines per game", "arm_episodic": "success ratio (deterministic policy)",
              "arm_continuing": "paths per episode (deterministic policy)"}[task]
    if cap and task == "arm_continuing":
        ylabel = f"paths per episode, cut at {cap:,} steps\n(deterministic policy)"
    ax.set(xlabel="env steps", ylabel=ylabel)
    ax.set_title(f"{figure_title(TASKS[task][0], task, 'evaluation episodes')}: each seed thin, mean bold, "
                 "no smoothing", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(out / name, dpi=120)
    plt.close(fig)


EVAL_LAST = 0.2  # a run's eval score: the mean of its evaluations in the last 20% of its env steps


def eval_score(steps, means):
    """A run's eval score: the mean of its evaluations after 80% of its last one's step, the end of a
    finished run (every evaluation plays the same number of episodes, so it is the mean over those
    episodes too)."""
    return float(means[steps > (1 - EVAL_LAST) * steps[-1]].mean())


def eval_score_before(steps, means):
    """The eval score had the run stopped at 80% of its last evaluation's step: the mean of its evaluations
    in (0.64 end, 0.8 end]; None if there are none."""
    end = (1 - EVAL_LAST) * steps[-1]
    inside = (steps > (1 - EVAL_LAST) * end) & (steps <= end)
    return float(means[inside].mean()) if inside.any() else None


def last_rise(by_seed):
    """The seeds' mean eval score's rise over the runs' last 20% of steps, (S(B) - S(0.8 B)) / S(B): the
    pilot's flatness measure applied to the grid's own runs. None if a run has no evaluation before the
    window or the mean score is not positive."""
    runs = [by_seed[seed] for seed in sorted(by_seed)]
    before = [eval_score_before(*run) for run in runs]
    now = np.mean([eval_score(*run) for run in runs])
    if any(b is None for b in before) or now <= 0:
        return None
    return (now - np.mean(before)) / now


def t_quantile(p, df):
    """Student t quantile (df > 0, 0.5 < p < 1): the t CDF integrated from its density, inverted by bisection."""
    log_c = math.lgamma((df + 1) / 2) - math.lgamma(df / 2) - 0.5 * math.log(df * math.pi)
    def cdf(x):
        t = np.linspace(0.0, x, 20_001)
        density = np.exp(log_c - (df + 1) / 2 * np.log1p(t * t / df))
        return 0.5 + float(np.sum((density[1:] + density[:-1]) / 2 * np.diff(t)))
    lo, hi = 0.0, 1.0
    while cdf(hi) < p:
        lo, hi = hi, 2 * hi
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if cdf(mid) < p else (lo, mid)
    return (lo + hi) / 2


def t_interval(values, level=0.95):
    """Student t CI of the mean over seeds: mean ± t_{n-1} sd / sqrt(n). With 5 seeds the percentile
    bootstrap covers only about 85% where it says 95%; this is the interval the eval tables use."""
    values = np.asarray(values, float)
    half = t_quantile(0.5 + level / 2, len(values) - 1) * values.std(ddof=1) / math.sqrt(len(values))
    return values.mean() - half, values.mean() + half


def welch_interval(a, b, level=0.95):
    """Welch's t CI of mean(a) - mean(b) (unequal variances; Welch-Satterthwaite degrees of freedom)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    diff = a.mean() - b.mean()
    if va + vb == 0:
        return diff, diff
    df = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    half = t_quantile(0.5 + level / 2, df) * math.sqrt(va + vb)
    return diff - half, diff + half


def difference_ci(a, b, n_boot=10_000, level=0.95, seed=0):
    """Percentile bootstrap CI of mean(a) - mean(b), the seeds of each resampled on their own."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    rng = np.random.default_rng(seed)
    diffs = (a[rng.integers(0, len(a), (n_boot, len(a)))].mean(axis=1)
             - b[rng.integers(0, len(b), (n_boot, len(b)))].mean(axis=1))
    return tuple(np.percentile(diffs, [50 * (1 - level), 50 * (1 + level)]))


def resolved_difference(a, b):
    """(mean(a) - mean(b), its Welch CI, its bootstrap CI, sign): sign +1 or -1 only where both CIs
    exclude 0, else 0."""
    welch, boot = welch_interval(a, b), difference_ci(a, b)
    sign = 1 if min(welch[0], boot[0]) > 0 else -1 if max(welch[1], boot[1]) < 0 else 0
    return float(np.mean(a) - np.mean(b)), welch, boot, sign


def seeds_for_precision(values, target=0.2):
    """The fewest seeds whose t CI half-width, t_{n-1} sd / sqrt(n), is at most `target` of the mean,
    with these seeds' mean and spread; inf if the mean is not positive."""
    values = np.asarray(values, float)
    mean, sd = values.mean(), values.std(ddof=1)
    if not np.isfinite(mean) or not np.isfinite(sd) or mean <= 0:
        return math.inf
    n = max(2, len(values))
    while t_quantile(0.975, n - 1) * sd / math.sqrt(n) > target * mean and n < 10_000:
        n += 1
    return n


def timed_processes(run):
    """The run's process_cpu.csv columns (grid.py: a row per process), or None unless grid.py timed
    every process of the run (its first row starts at step 0)."""
    if not (run / "process_cpu.csv").exists():
        return None
    processes = read_csv(run / "process_cpu.csv")
    return processes if "start_step" in processes and processes["start_step"][0] == 0 else None


def non_training_share(run):
    """The share of a finished run's process CPU that was not training: 1 - its last train_cpu_s
    (evals.csv) / the CPU of its processes (timed_processes). Evaluations, start-up, and steps redone
    after a resume from a checkpoint. None without final.json, evaluations or every process timed."""
    if not all((run / n).exists() for n in ("final.json", "evals.csv")):
        return None
    evals, processes = read_csv(run / "evals.csv"), timed_processes(run)
    if not evals or processes is None:
        return None
    return 1 - evals["train_cpu_s"][-1] / processes["cpu_s"].sum()


def eval_scores(evals):
    """{setting: [eval score of each seed, in seed order]}."""
    return {setting: [eval_score(*by_seed[seed]) for seed in sorted(by_seed)] for setting, by_seed in evals.items()}


def best_mean(scores):
    """The highest mean eval score over the settings ({setting: per seed}), 0 if there are none."""
    return max((np.mean(v) for v in scores.values() if len(v)), default=0.0)


def fmt_interval(values):
    """'mean [t CI]' over seeds, or the one seed's value."""
    if len(values) < 2:
        return f"{np.mean(values):.4g}"
    low, high = t_interval(values)
    return f"{np.mean(values):.4g} [{low:.4g}, {high:.4g}]"


STARTED = 0.05  # a run has started to learn once it scores 5% of the best: the eval tables and pilot.py


def eval_table(task, evals, shares=(), left_out=0, episodes=None, cap=None):
    """The task's eval scores per setting (finished runs): mean [95% t CI over seeds], the CI half-width
    as a share of the mean (and the seeds that would bring it to 20% where it is more), each seed; then
    adaptive minus the best fixed gamma with its Welch and bootstrap CIs."""
    what = {"tetris": "greedy lines per game (the most probable placement",
            "arm_episodic": "success ratio of the deterministic policy (the tanh of the mean action",
            "arm_continuing": "paths per episode of the deterministic policy (episodes cut at "
                              + (f"{cap:,} steps; training episodes run to the env's time limit" if cap else "a cap")}[task]
    what += f"; {episodes} episodes per evaluation)" if episodes else ")"
    lines = [f"Evaluation: {what}, averaged over the evaluations in each finished run's last {EVAL_LAST:.0%} of env "
             "steps. Mean [95% Student t CI over seeds]; ± is the CI's half-width as a share of the mean, with the "
             "fewest seeds that would bring it to 20% (t_{n−1} sd / √n, from these seeds' spread) where it is above. "
             f"Started: the seeds scoring at least {STARTED:.0%} of the best setting's mean (the pilot's rule for a run "
             "that has started to learn). Rise: the change of the seeds' mean score over the runs' last 20% of steps, "
             "(S(B) − S(0.8 B)) / S(B), where S(B) is the score had the runs stopped at B; under 10% is the pilot's "
             "\"flat\".",
             "", "| setting | eval score | ± | started | rise over the last 20% | per seed |", "|---|---|---|---|---|---|"]
    if left_out:
        lines[0] += f" {left_out} unfinished run{'s' if left_out > 1 else ''} left out."
    if len(shares):
        lines[0] += (f" Not training (evaluations, start-up, steps redone after a resume): {np.median(shares):.1%} of a "
                     f"run's process CPU, median over {len(shares)} runs, at most {np.max(shares):.1%} "
                     "(grid.py's process_cpu.csv against evals.csv's train_cpu_s).")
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
            spread = f"{share:.0%}" + (f" (20% needs {seeds_for_precision(values)} seeds)" if share > 0.2 else "")
        started = f"{int((values >= STARTED * top).sum())} of {len(values)}" if top > 0 else "–"
        rise = last_rise(evals[setting])
        rise = None if rise is None else rise if abs(rise) >= 0.005 else 0.0  # no "-0%"
        lines.append(f"| {label(setting)} ({seed_count(len(values))}) | {fmt_interval(values)} | {spread} | {started} | "
                     f"{'–' if rise is None else f'{rise:+.0%}'} | {per_seed(values)} |")
    fixed = [k for k in scores if k.startswith("fixed")]
    adaptive = next((k for k in ("adaptive", "adaptive_td") if k in scores), None)
    if fixed and adaptive and min(len(scores[adaptive]), *(len(scores[k]) for k in fixed)) > 1:
        best = max(fixed, key=lambda k: np.mean(scores[k]))
        diff, welch, boot, sign = resolved_difference(scores[adaptive], scores[best])
        verdict = {1: "adaptive higher", -1: "adaptive lower", 0: "no difference resolved"}[sign]
        lines += ["", f"Adaptive − the fixed γ with the best mean ({label(best)}): **{diff:+.4g}**, 95% CI "
                  f"[{welch[0]:+.4g}, {welch[1]:+.4g}] (Welch t), [{boot[0]:+.4g}, {boot[1]:+.4g}] (bootstrap over "
                  f"seeds, each setting resampled on its own): {verdict} (resolved only where both exclude 0)."]
    return "\n".join(lines) + "\n"


TOOK_OFF = 0.25  # a run has taken off at its first evaluation scoring a quarter of the best setting's mean


def take_off_step(steps, means, threshold):
    """The env step of a run's first evaluation scoring at least `threshold`, or None."""
    reached = steps[means >= threshold]
    return float(reached[0]) if len(reached) else None


def take_off_table(evals, threshold):
    """Per finished run: when it took off (its first evaluation at `threshold`, TOOK_OFF of the best
    setting's mean eval score; one evaluation's noise crosses the 5% of "started"), its eval score and
    that score's rise over its last 20% of steps."""
    seeds = sorted({seed for by_seed in evals.values() for seed in by_seed})
    lines = [f"When each run took off: the env step of its first evaluation scoring at least {TOOK_OFF:.0%} of the best "
             f"setting's mean ({threshold:.3g}; – if none did), then its eval score and, in brackets, that "
             "score's rise over the run's last 20% of steps, (S(B) − S(0.8 B)) / S(B).", "",
             "| setting | " + " | ".join(f"seed {seed}" for seed in seeds) + " |", "|---|" + "---|" * len(seeds)]
    for setting in sorted(evals, key=setting_order):
        cells = []
        for seed in seeds:
            if seed not in evals[setting]:
                cells.append("")
                continue
            steps, means = evals[setting][seed]
            start, now, before = take_off_step(steps, means, threshold), eval_score(steps, means), eval_score_before(steps, means)
            rise = f" ({(now - before) / now:+.0%})" if before is not None and now > 0 else ""
            cells.append(f"{'–' if start is None else f'{start:,.0f}'}: {now:.3g}{rise}")
        lines.append(f"| {label(setting)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def final_gamma1(runs):
    """{setting: {seed: the last logged γ1}}."""
    return {setting: {seed: float(up["gamma1"][-1]) for seed, (_, up) in sorted(by_seed.items())}
            for setting, by_seed in runs.items()}


def gamma_figure(task, runs, out):
    fig, ax = plt.subplots(figsize=(8.5, 4))
    finals = final_gamma1(runs)
    for setting in sorted(runs, key=setting_order):
        c = color(setting, runs)
        series = [(up["global_step"], up["gamma1"], up["gamma2"]) for _, up in runs[setting].values()]
        for step, g1, g2 in series:
            ax.plot(step, g1, color=c, lw=0.5, alpha=0.5)
            if setting.startswith("adaptive"):
                ax.plot(step, g2, color=c, lw=0.5, alpha=0.5, ls="--")
        name = label(setting)
        if setting.startswith("adaptive"):
            name += " γ1, final per seed: " + ", ".join(f"{g:.3f}" for g in finals[setting].values())
        length = min(len(s[0]) for s in series)
        ax.plot(series[0][0][:length], np.mean([s[1][:length] for s in series], axis=0), color=c, lw=2, label=name)
        if setting.startswith("adaptive"):
            ax.plot(series[0][0][:length], np.mean([s[2][:length] for s in series], axis=0), color=c, lw=2,
                    ls="--", label=f"{label(setting)} γ2")
    ax.set_xscale("log")  # the discounts meet within the first few percent of a run: a linear axis hides it
    ax.set(xlabel="env steps (log scale)", ylabel="γ",
           title=figure_title(TASKS[task][2], task, "γ (thin: seeds, bold: mean)"))
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(out / TASKS[task][2], dpi=120, bbox_inches="tight")  # the legend's final γ1 list runs long
    plt.close(fig)


def summarize(values):
    values = np.asarray(values, float)
    if len(values) < 2:
        return f"{values.mean():.4g}"
    low, high = bootstrap_ci(values)
    return f"{values.mean():.4g} [{low:.4g}, {high:.4g}]"


def per_seed(values):
    return ", ".join(f"{v:.4g}" for v in values)


def table(task, runs, finals, counts, critics):
    """A task's training table (the paper's Table 2, 3 or 4) over `runs`; counts: each row's seed count
    as drawn_runs gives it."""
    lines = [f"### {TASKS[task][3]}", ""]
    if critics:
        named = {t: [label(k) for k in sorted(runs, key=setting_order) if t in critics.get(k, set())] for t in ("td", "mc")}
        td = "Eq. 17's one-step target r + γ_i V(s') (td, ppo_adg.py's default)"
        mc = "the T-step return G_t(γ_i) (mc, `--critic-target mc`, the default of the earlier code)"
        if not named["mc"] or not named["td"]:
            lines += [f"Critic targets, from each run's args.json: every row {td if named['td'] else mc}.", ""]
        else:
            lines += [f"Critic targets, from each run's args.json: {td} for {', '.join(named['td'])}; {mc} for "
                      f"{', '.join(named['mc'])}.", ""]
    if task == "arm_episodic":
        lines += ["Final success ratio: goals reached in each run's last 100 episodes. "
                  "Mean [95% bootstrap CI over seeds], then each seed.", "",
                  "| setting | success ratio | per seed | final γ1 | paper: success | paper: γ1 |", "|---|---|---|---|---|---|"]
    else:
        what = "lines cleared in one game" if task == "tetris" else "paths completed in one episode"
        lines += [f"Maximum: the most {what}, over all of training. Average: mean over each run's last "
                  f"{LAST_FRACTION:.0%} of episodes. Mean [95% bootstrap CI over seeds], then each seed.", "",
                  "| setting | maximum | average | per seed (max / avg) | final γ1 | paper: max | paper: avg | paper: γ1 |",
                  "|---|---|---|---|---|---|---|---|"]
    for setting in sorted(runs, key=setting_order):
        seeds = sorted(runs[setting])
        g1 = [finals[setting][s] for s in seeds]
        paper = PAPER[task].get("adaptive" if setting.startswith("adaptive") else setting)
        if task == "arm_episodic":
            success = [runs[setting][s][0]["goal_reached"][-100:].mean() for s in seeds]
            ours = f"{summarize(success)} | {per_seed(success)} | {per_seed(g1)}"
        else:
            key = "lines" if task == "tetris" else "paths"
            ep = [runs[setting][s][0] for s in seeds]
            maxima = [e.get(key + "_max", e[key]).max() for e in ep]
            averages = [weighted_tail_mean(e[key], e["weight"], LAST_FRACTION) for e in ep]
            ours = (f"{summarize(maxima)} | {summarize(averages)} | "
                    f"{' ; '.join(f'{a:.4g} / {b:.4g}' for a, b in zip(maxima, averages))} | {per_seed(g1)}")
        theirs = " | ".join(str(v) for v in paper) if paper else " | ".join("–" for _ in PAPER[task]["adaptive"])
        lines.append(f"| {label(setting)} ({counts[setting]}) | {ours} | {theirs} |")
    return "\n".join(lines) + "\n"


# ---- is the meeting point a coin flip? Eq. 12 replayed with fair-coin signs ----------------------
NULL_DRAWS = 10_000
PAPER_MEETING = {"tetris": 0.7214, "arm_episodic": 0.98, "arm_continuing": 0.7591}


def null_meeting_points(sigmas, c, gamma1_init=0.5, gamma2_init=0.99, draws=NULL_DRAWS, seed=0):
    """Where Eq. 12 makes gamma1 and gamma2 meet if the sign of mean A(gamma1) - mean A(gamma2) were a
    fair coin, `draws` times, with a run's own step sizes c / sigma_t (its logged sigmas, in order).

    Either branch of Eq. 12 closes the gap gamma2 - gamma1 by c / sigma_t, so when they meet is fixed
    by the sigmas alone; where is gamma1_init plus the steps that went to gamma1 (heads), the last
    step only as far as the gap left. With sigma = 1 and c = 0.01 from (0.5, 0.99): 49 steps, the
    meeting point 0.5 + 0.01 x Binomial(49, 1/2), mean 0.745, sd 0.035."""
    steps = c / np.asarray(sigmas, float)
    gap = gamma2_init - gamma1_init
    closed = np.cumsum(steps)
    k = int(np.searchsorted(closed, gap * (1 - 1e-12))) + 1  # steps until the gap closes
    if k > len(steps):
        raise ValueError(f"the {len(steps)} logged sigmas end before the gap of {gap:g} closes")
    moves = steps[:k].copy()
    moves[-1] = gap - (closed[k - 2] if k > 1 else 0.0)  # the last step stops at the other discount
    heads = np.random.default_rng(seed).random((draws, k)) < 0.5
    return gamma1_init + heads @ moves


def binomial_p_two_sided(k, n):
    """Two-sided p-value of k heads in n fair-coin flips (exact; the distribution is symmetric)."""
    tail = sum(math.comb(n, i) for i in range(min(k, n - k) + 1)) / 2 ** n
    return min(1.0, 2 * tail)


def adaptive_runs(folder):
    """Every adaptive run under `folder` as {seed, c, gamma1_init, gamma2_init, updates}; the old c
    sweep (`ppo_csweep`) kept only its gamma trajectories, gammas_c<C>_s<S>.csv, at the defaults."""
    found = []
    for path in sorted(folder.glob("gammas_c*_s*.csv")) if folder.is_dir() else []:
        c, seed = path.stem[len("gammas_c"):].split("_s")
        found.append(dict(seed=int(seed), c=float(c), gamma1_init=0.5, gamma2_init=0.99, total_steps=None,
                          updates=read_csv(path)))
    if not folder.is_dir():
        return found
    for run in [folder] if (folder / "args.json").exists() else sorted(p for p in folder.iterdir() if p.is_dir()):
        updates = next((run / n for n in ("updates.csv", "updates.csv.gz") if (run / n).exists()), None)
        if updates and (run / "args.json").exists():
            args = json.loads((run / "args.json").read_text())
            if args["gamma"] == "adaptive":
                found.append(dict(seed=int(args["seed"]), c=float(args.get("c", args.get("adapt_step"))),
                                  gamma1_init=args["gamma1_init"], gamma2_init=args["gamma2_init"],
                                  total_steps=args.get("total_steps"), updates=read_csv(updates)))
    return found


def coin_flip_test(run):
    """One run's row: two-critic updates, the share with mean A(gamma1) < mean A(gamma2) and its
    two-sided binomial p-value, the meeting gamma1, the env step it met at (and its share of the run's
    budget) and its percentile among the null's meeting points."""
    up = run["updates"]
    two = ~np.isnan(up["adv2_mean"])
    lower = int((up["adv1_mean"][two] < up["adv2_mean"][two]).sum())
    met = np.flatnonzero(up["gamma1"] == up["gamma2"])
    row = dict(seed=run["seed"], c=run["c"], n=int(two.sum()), share=lower / max(1, two.sum()),
               p=binomial_p_two_sided(lower, int(two.sum())), meeting=float("nan"), null=None, percentile=float("nan"),
               met_step=None, met_share=None)
    if len(met):  # a run that never met (or was cut short) has no meeting point to place
        row["meeting"] = meeting = float(up["gamma1"][met[0]])
        row["met_step"] = int(up["global_step"][met[0]])
        if run.get("total_steps"):
            row["met_share"] = row["met_step"] / run["total_steps"]
        with contextlib.suppress(ValueError):  # sigmas that cannot close the gap: not Eq. 12's own log
            row["null"] = null = null_meeting_points(up["sigma"], run["c"], run["gamma1_init"], run["gamma2_init"])
            row["percentile"] = 100 * float((null < meeting).mean() + 0.5 * (null == meeting).mean())
    return row


COIN_FLIP_GROUPS = [  # (title, task, folder under figures/data): the grids, then the earlier runs
    ("Tetris", "tetris", "tetris"), ("Episodic arm", "arm_episodic", "arm_episodic"),
    ("Continuing arm", "arm_continuing", "arm_continuing"),
    ("Tetris, earlier learner, Eq. 17 critics (td)", "tetris", "tetris_adaptive"),
    ("Tetris, earlier learner, T-step critics (mc)", "tetris", "earlier/tetris"),
    ("Tetris c sweep, td", "tetris", "tetris_csweep"), ("Tetris c sweep, mc", "tetris", "ppo_csweep"),
    ("Episodic arm (earlier δ)", "arm_episodic", "earlier/arm_episodic"),
    ("Continuing arm (earlier δ)", "arm_continuing", "earlier/arm_continuing"),
    ("Episodic arm, the paper's δ (sac_delta)", "arm", "sac_delta/episodic"),
    ("Continuing arm, the paper's δ (sac_delta)", "arm", "sac_delta/continuing")]


def adaptive_groups(data):
    """(title, task, adaptive runs) for every group of COIN_FLIP_GROUPS the committed logs hold, each
    group's logs read once for both the coin-flip and the move-order analyses."""
    groups = [(title, task, adaptive_runs(data / folder)) for title, task, folder in COIN_FLIP_GROUPS]
    return [(title, task, runs) for title, task, runs in groups if runs]


def coin_flip_groups(groups):
    """(title, task, coin_flip_test rows) for each of adaptive_groups."""
    return [(title, task, [coin_flip_test(r) for r in runs]) for title, task, runs in groups]


def coin_flip_figure(groups, out):
    main = [next(g for g in groups if g[1] == task and "sweep" not in g[0]) for task in PAPER_MEETING
            if any(g[1] == task for g in groups)]  # one panel per task: its grid, else its earlier runs
    fig, axes = plt.subplots(1, len(main), figsize=(3.2 * len(main), 3.2), squeeze=False, sharey=False)
    for ax, (title, task, rows) in zip(axes[0], main):
        rows = [r for r in rows if r["null"] is not None]
        if not rows:
            continue
        pooled = np.concatenate([r["null"] for r in rows])
        ax.hist(pooled, bins=np.linspace(0.5, 0.99, 50), density=True, color="0.75", zorder=0, label="null")
        for i, r in enumerate(rows):
            ax.axvline(r["meeting"], color="tab:red", lw=1.2, label="meeting γ1, each seed" if i == 0 else None)
        ax.axvline(PAPER_MEETING[task], color="black", ls="--", label="the paper's meeting γ1")
        ax.set(title=f"{title}, {len(rows)} seeds", xlabel="γ1 where γ1 meets γ2", yticks=[])
    handles, labels = [], []
    for ax in axes[0]:  # the first panel that drew something: a skipped one has no legend entries
        if not labels:
            handles, labels = ax.get_legend_handles_labels()
    labels = [f"coin-flip null: Eq. 12 replayed {NULL_DRAWS:,} times per run with its own σ and c, fair-coin signs"
              if name == "null" else name for name in labels]
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(out / "fig_null_meeting.png", dpi=120)
    plt.close(fig)


def coin_flip_table(groups, which=""):
    lines = [f"### Is the meeting point a coin flip?{which}", "",
             "Per adaptive run: the two-critic updates (PPO) or adaptation intervals (SAC), the share of them with "
             "mean A(γ1) < mean A(γ2) (γ1 moves up) and its two-sided binomial p-value against 1/2, the meeting γ1 "
             "and the env step it met at (with its share of the run's budget), "
             f"and where it falls among {NULL_DRAWS:,} meeting points of Eq. 12 replayed with the run's own σ sequence "
             "and c but fair-coin signs (null mean and 95% range).", "",
             "| runs | seed | c | two-critic updates | share A(γ1) < A(γ2) | p (binomial) | meeting γ1 | met at env step (share of the run) | null: mean [2.5%, 97.5%] | percentile |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    for title, _, rows in groups:
        for r in sorted(rows, key=lambda r: (r["c"], r["seed"])):
            meeting = f"{r['meeting']:.4f}" if r["meeting"] == r["meeting"] else "not met"
            null, where = "–", "–"
            if r["null"] is not None:
                lo, hi = np.percentile(r["null"], [2.5, 97.5])
                null, where = f"{r['null'].mean():.3f} [{lo:.3f}, {hi:.3f}]", f"{r['percentile']:.0f}"
            when = ("–" if r["met_step"] is None else f"{r['met_step']:,}" if r["met_share"] is None
                    else f"{r['met_step']:,} ({100 * r['met_share']:.1f}%)")
            lines.append(f"| {title} | {r['seed']} | {r['c']:g} | {r['n']} | {r['share']:.2f} | {r['p']:.2g} | "
                         f"{meeting} | {when} | {null} | {where} |")
    return "\n".join(lines) + "\n"


def move_order(run, draws=NULL_DRAWS, seed=0):
    """When each discount moved, in one adaptive run, over its two-critic updates where Eq. 12 moved one:
    - `lead`: how many moves in a row, from the first, moved gamma2 down; `gamma2_lead`: gamma2 after
      them; `lead_p`: the chance of a lead that long if the signs were exchangeable (the coin-flip
      null, given the run's counts): C(n2, lead) / C(n, lead);
    - `order`: P(a gamma1 move comes after a gamma2 move), the Mann-Whitney AUC of their positions
      (0.5 interleaved at random, 1 every gamma2 move first), with a two-sided permutation p-value
      from `draws` random placements of the gamma1 moves among the moves (+1 in numerator and
      denominator, so never 0);
    - the mean A(gamma1) and A(gamma2) over each kind of move.
    Every row has `moves` (True: gamma1 moved up); the rest is None where only one discount moved.
    None for a run that logged no advantage means (the old c sweep's gammas_*.csv)."""
    up = run["updates"]
    if "adv2_mean" not in up:
        return None
    two = ~np.isnan(up["adv2_mean"])
    a1, a2, gamma2 = up["adv1_mean"][two], up["adv2_mean"][two], up["gamma2"][two]
    moved = a1 != a2
    gamma1_up, a1, a2, gamma2 = (a1 < a2)[moved], a1[moved], a2[moved], gamma2[moved]
    n, n1 = len(gamma1_up), int(gamma1_up.sum())
    row = dict(seed=run["seed"], c=run["c"], n1=n1, n2=n - n1, moves=gamma1_up, lead=None)
    if n1 == 0 or n1 == n:
        return row
    lead = int(np.argmax(gamma1_up))  # the first gamma1 move's position = the gamma2 moves before it
    pairs = n1 * (n - n1)
    order = (np.flatnonzero(gamma1_up).sum() - n1 * (n1 - 1) / 2) / pairs  # pairs (gamma2 move, later gamma1 move)
    placed = np.random.default_rng(seed).random((draws, n)).argsort(1)[:, :n1]  # n1 random positions among n
    null = (placed.sum(1) - n1 * (n1 - 1) / 2) / pairs
    extreme = min((null >= order - 1e-12).sum(), (null <= order + 1e-12).sum())
    row.update(lead=lead, gamma2_lead=float(gamma2[lead - 1]) if lead else run["gamma2_init"],
               lead_p=math.comb(n - n1, lead) / math.comb(n, lead), order=float(order),
               p=min(1.0, 2 * (1 + extreme) / (draws + 1)),
               gamma2_moves=(float(a1[~gamma1_up].mean()), float(a2[~gamma1_up].mean())),
               gamma1_moves=(float(a1[gamma1_up].mean()), float(a2[gamma1_up].mean())))
    return row


def move_order_table(groups, which=""):
    lines = [f"### When does each discount move?{which}", "",
             "Per adaptive run, over the two-critic updates (PPO) or adaptation intervals (SAC) in which Eq. 12 moved "
             "a discount. γ2 moves, γ1 moves: how many of each. Lead: the γ2 moves before γ1's first, and γ2 after "
             "them; p (lead): the chance of a lead that long if the moves came in random order (the coin-flip null, "
             "given the counts). Order: the share of (γ2 move, γ1 move) pairs in which the γ1 move is the later, "
             "0.5 when they are interleaved at random and 1 when every γ2 move comes first, with its two-sided "
             f"permutation p-value ({NULL_DRAWS:,} random placements). Then the mean A(γ1), A(γ2) over each kind of move. For PPO (GAE, λ = 1 here) a batch's "
             "mean advantage is its critic's mean error against the T-step return bootstrapped from its own V(s_T): "
             "negative when the critic over-estimates, positive when it lags; returns scale with 1/(1−γ), so A(γ2) "
             "is larger in size either way. For SAC, Eq. 22's A(γ_i) = Q_i(s, a) − α log π(a|s) − V_i(s) on replayed "
             "(s, a). Meeting γ1 is in the coin-flip table.", "",
             "| runs | seed | c | γ2 moves | γ1 moves | lead: moves, γ2 after | p (lead) | order | p (order) | "
             "A(γ1), A(γ2) when γ2 moved | A(γ1), A(γ2) when γ1 moved |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for title, task, rows in groups:
        for r in sorted(rows, key=lambda r: (r["c"], r["seed"])):
            cells = ("– | – | – | – | – | –" if r["lead"] is None else
                     f"{r['lead']}, {r['gamma2_lead']:.4f} | {r['lead_p']:.2g} | {r['order']:.2f} | {r['p']:.2g} | "
                     f"{r['gamma2_moves'][0]:+.3f}, {r['gamma2_moves'][1]:+.3f} | "
                     f"{r['gamma1_moves'][0]:+.3f}, {r['gamma1_moves'][1]:+.3f}")
            lines.append(f"| {title} | {r['seed']} | {r['c']:g} | {r['n2']} | {r['n1']} | {cells} |")
    return "\n".join(lines) + "\n" if len(lines) > 4 else ""


def move_order_groups(groups):
    """(title, task, move_order rows) for those of adaptive_groups whose runs log advantage means."""
    found = []
    for title, task, runs in groups:
        rows = [r for r in map(move_order, runs) if r is not None]
        found += [(title, task, rows)] if rows else []
    return found


def move_order_figure(groups, out):
    """One panel per group (each task's grid, else its earlier runs, and the earlier Tetris critics):
    a strip per seed of Eq. 12's moves in the order they came, gamma2 down blue, gamma1 up red."""
    path = out / "fig_move_order.png"
    titles = {g[0] for g in groups}
    wanted = ["Tetris", "Tetris, earlier learner, Eq. 17 critics (td)", "Tetris, earlier learner, T-step critics (mc)",
              "Episodic arm" if "Episodic arm" in titles else "Episodic arm (earlier δ)",
              "Continuing arm" if "Continuing arm" in titles else "Continuing arm (earlier δ)"]
    panels = [g for name in wanted for g in groups if g[0] == name]
    if not panels:
        path.unlink(missing_ok=True)  # no stale figure from other data
        return
    cols = min(3, len(panels))
    rows_n = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 2.4 * rows_n + 0.6), squeeze=False)
    colours = matplotlib.colors.ListedColormap(["tab:blue", "tab:red"])
    for ax, (title, _, rows) in zip(axes.flat, panels):
        rows = sorted(rows, key=lambda r: r["seed"])
        strips = np.full((len(rows), max(len(r["moves"]) for r in rows)), np.nan)
        for i, r in enumerate(rows):
            strips[i, :len(r["moves"])] = r["moves"]
        ax.imshow(strips, aspect="auto", cmap=colours, vmin=0, vmax=1, interpolation="nearest")
        ax.set(title=title, xlabel="moves of Eq. 12, in order", yticks=range(len(rows)),
               yticklabels=[f"seed {r['seed']}" for r in rows])
        ax.title.set_fontsize(9)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    handles = [matplotlib.patches.Patch(color="tab:blue", label="γ2 moved down: mean A(γ1) > mean A(γ2)"),
               matplotlib.patches.Patch(color="tab:red", label="γ1 moved up: mean A(γ1) < mean A(γ2)")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle("Eq. 12's moves in the order they came, one strip per seed (no smoothing)", fontsize=10)
    height = 2.4 * rows_n + 0.6
    fig.tight_layout(rect=(0, 0.35 / height, 1, 1 - 0.3 / height))
    fig.savefig(path, dpi=120)
    plt.close(fig)


def csweep_table(data):
    """Where and when gamma1 met gamma2 against c, for both critic targets (Tetris, 2 seeds each)."""
    found = {}
    for target, folder in (("mc", "ppo_csweep"), ("td", "tetris_csweep")):
        for run in adaptive_runs(data / folder):
            up = run["updates"]
            met = np.flatnonzero(up["gamma1"] == up["gamma2"])
            found.setdefault(run["c"], {}).setdefault(target, []).append(
                (run["seed"], float(up["gamma1"][met[0]]) if len(met) else None, int(up["update"][met[0]]) if len(met) else None))
    if not found:
        return ""
    lines = ["### The meeting point against c (Tetris, adaptive, seeds 1 and 2)", "",
             "T-step critics (mc): `figures/data/ppo_csweep/` (600k placements; 1.5M for c = 0.001). Eq. 17 critics "
             "(td): grid `tetris_csweep` (1.5M). Meeting γ1 per seed (met at update).", "",
             "| c | mc: meeting γ1 | td: meeting γ1 |", "|---|---|---|"]
    for c in sorted(found):
        cells = []
        for target in ("mc", "td"):
            runs = sorted(found[c].get(target, []))
            cells.append(" ; ".join(f"{g:.4f} ({u})" if g is not None else "not met" for _, g, u in runs) or "–")
        lines.append(f"| {c:g} | {cells[0]} | {cells[1]} |")
    return "\n".join(lines) + "\n"


def delta_table(folder):
    """sigma (Eq. 13) from each delta that figures/sac_delta_probe.py logs, per arm task."""
    names = {"v_interval": "V_ψ1's TD error, mean over the interval's 100 batches (sac_adg.py)",
             "v_single": "V_ψ1's TD error, one batch of 128", "q_single": "Q_θ1's TD error, one batch (before)"}
    lines = ["### Which δ for SAC's σ (Eq. 13)?", "",
             "σ_t = 1 + |δ_{t−1} − δ_t| / δ_t from three measures of δ logged side by side in one run per arm task "
             "(`figures/sac_delta_probe.py`, seed 1, 60k steps, adaptive). Every adaptation interval of the run.", "",
             "| task | δ | intervals | σ median | σ 90th pct | σ max | mean step c/σ, in units of c |",
             "|---|---|---|---|---|---|---|"]
    for run in sorted(p for p in folder.iterdir() if (p / "deltas.csv").exists()) if folder.is_dir() else []:
        deltas = read_csv(run / "deltas.csv")
        for key, name in names.items():
            d = deltas[key]
            sigma = 1 + np.abs(d[:-1] - d[1:]) / np.maximum(d[1:], 1e-8)
            lines.append(f"| {run.name} | {name} | {len(sigma)} | {np.median(sigma):.2f} | "
                         f"{np.percentile(sigma, 90):.2f} | {sigma.max():.1f} | {np.mean(1 / sigma):.2f} |")
    return "\n".join(lines) + "\n" if len(lines) > 6 else ""


COIN_MEETING = (0.5 + 0.99) / 2  # the mean meeting point of Eq. 12 with fair-coin signs from (0.5, 0.99)


def claims_table(results):
    """The paper's claims, each checked on the grids' eval scores: results {task: (eval scores {setting:
    per seed}, final gamma1 {setting: {seed: g}})}. A difference counts as resolved only where its Welch
    t CI and its bootstrap CI both exclude 0 (resolved_difference); otherwise the verdict says
    'not resolved'."""
    lines = ["### The paper's claims, checked on the eval scores", "",
             "Eval score: each finished run's mean over the evaluations in its last 20% of steps. A difference is "
             "resolved where its 95% Welch t CI and its bootstrap CI over seeds both exclude 0; intervals shown are "
             "Welch's (differences) and Student t (means). The rules: *beats every fixed γ*, adaptive resolved above "
             "each; *near the best*, both CIs of adaptive − best within ±10% of the best's score; *γ1 meets near the "
             "best*, the fixed γ nearest the mean meeting γ1 is the best or tied with it (not resolved below it), "
             "while some fixed γ is resolved below the best (with the verdict a fair coin's mean meeting point, "
             f"{COIN_MEETING:.3f}, would get: the yardstick of the coin-flip table); *the highest fixed γ is best* (the paper's Figure 12), "
             "no fixed γ resolved above it; *γ = 0.99 is worst* (the paper's Figure 14), resolved below every other "
             "setting, the increasing schedule included.", "",
             "| claim | task | measured | verdict |", "|---|---|---|---|"]
    names = {"tetris": "Tetris", "arm_episodic": "episodic arm", "arm_continuing": "continuing arm"}
    skipped = []
    for task, (scores, finals) in results.items():
        fixed = {k: v for k, v in scores.items() if k.startswith("fixed")}
        if "adaptive" not in scores or len(fixed) < 2 or min(map(len, scores.values())) < 2:
            skipped.append(names[task])
            continue
        ranked = sorted(fixed, key=lambda k: -np.mean(fixed[k]))
        best = ranked[0]
        against = {k: resolved_difference(scores["adaptive"], fixed[k]) for k in ranked}
        diff, welch, boot, _ = against[best]
        measured = (f"adaptive {fmt_interval(scores['adaptive'])}; best fixed, {label(best)}, {fmt_interval(fixed[best])}; "
                    f"adaptive − it {diff:+.3g} [{welch[0]:+.3g}, {welch[1]:+.3g}]")
        if task == "arm_episodic":
            band = 0.1 * np.mean(fixed[best])
            lo, hi = min(welch[0], boot[0]), max(welch[1], boot[1])  # both intervals must lie in the band
            verdict = ("holds: both CIs lie within ±10% of the best's score" if -band <= lo and hi <= band
                       else "fails: adaptive is more than 10% below the best" if hi < -band
                       else "fails the other way: adaptive is more than 10% above the best" if lo > band
                       else "not resolved: a CI reaches past ±10% of the best's score")
            lines.append(f"| adaptive is near the best fixed γ | {names[task]} | {measured} | {verdict} |")
        else:
            beaten = [k for k in ranked if against[k][3] > 0]
            verdict = ("holds: above every fixed γ" if len(beaten) == len(ranked) else
                       f"fails: below {label(best)}" if against[best][3] < 0 else
                       f"not resolved: above {len(beaten)} of {len(ranked)} fixed γ, not resolved from "
                       f"{', '.join(label(k) for k in ranked if k not in beaten)}")
            lines.append(f"| adaptive beats every fixed γ | {names[task]} | {measured} | {verdict} |")
        met = np.array(list(finals["adaptive"].values()))
        top = [k for k in ranked if k == best or resolved_difference(fixed[best], fixed[k])[3] == 0]
        def nearest_fixed(gamma):
            return f"fixed{min((float(k[5:]) for k in fixed), key=lambda g: abs(g - gamma))!r}"
        def meets_near_best(gamma):
            """(kind, verdict) for a mean meeting point gamma."""
            nearest = nearest_fixed(gamma)
            if nearest not in top:
                return "fails", f"fails: the nearest fixed γ, {nearest[5:]}, is resolved below the best"
            if len(top) == len(fixed):
                return "not resolved", "not resolved: no fixed γ is resolved from the best"
            below = ", ".join(k[5:] for k in ranked if k not in top)
            return "holds", (f"holds: the nearest fixed γ, {nearest[5:]}, is the best" if nearest == best else
                             f"holds: the nearest fixed γ, {nearest[5:]}, is tied with the best, {best[5:]}; "
                             f"resolved below it: {below}")
        coin = {"holds": "hold too", "fails": "fail", "not resolved": "not be resolved"}[meets_near_best(COIN_MEETING)[0]]
        lines.append(f"| γ1 meets near the best fixed γ | {names[task]} | final γ1 {fmt_interval(met)}; fixed γ by mean "
                     f"score: {', '.join(k[5:] for k in ranked)}; tied with the best: {', '.join(k[5:] for k in top)}; "
                     f"a fair coin's mean meeting point, {COIN_MEETING:.3f} (nearest {nearest_fixed(COIN_MEETING)[5:]}), would {coin} | {meets_near_best(met.mean())[1]} |")
        if task == "arm_episodic":
            highest = max(fixed, key=lambda k: float(k[5:]))
            over_highest = {k: resolved_difference(fixed[k], fixed[highest]) for k in ranked}
            above = [k for k in ranked if over_highest[k][3] > 0]
            verdict = (f"fails: below {', '.join(label(k) for k in above)}" if above else
                       f"holds: {label(highest)} has the best mean" if highest == best else
                       f"not resolved: {label(best)} has the higher mean")
            diff, welch, _, _ = over_highest[best]
            lines.append(f"| the highest fixed γ is best | {names[task]} | {label(highest)} {fmt_interval(fixed[highest])}; "
                         f"best fixed, {label(best)}, {fmt_interval(fixed[best])}; it − {label(highest)} {diff:+.3g} "
                         f"[{welch[0]:+.3g}, {welch[1]:+.3g}] | {verdict} |")
        if task == "arm_continuing" and "fixed0.99" in fixed:
            others = sorted((k for k in scores if k != "fixed0.99"), key=lambda k: np.mean(scores[k]))
            worst = others[0]  # the lowest of the others
            over_099 = {k: resolved_difference(scores[k], fixed["fixed0.99"]) for k in others}
            diff, welch, _, _ = over_099[worst]
            above = [k for k in others if over_099[k][3] > 0]
            below = [k for k in others if over_099[k][3] < 0]
            verdict = ("holds: below every other setting" if len(above) == len(others) else
                       f"fails: above {', '.join(label(k) for k in below)}" if below else
                       f"not resolved: below {len(above)} of {len(others)} other settings, not resolved from "
                       f"{', '.join(label(k) for k in others if k not in above)}")
            lines.append(f"| γ = 0.99 is worst | {names[task]} | γ = 0.99 {fmt_interval(fixed['fixed0.99'])}; the lowest "
                         f"of the others, {label(worst)}, {fmt_interval(scores[worst])}; it − γ = 0.99 {diff:+.3g} "
                         f"[{welch[0]:+.3g}, {welch[1]:+.3g}] | {verdict} |")
    if skipped:
        lines += ["", f"Not checked (a setting with fewer than 2 finished seeds, or no adaptive row): {', '.join(skipped)}."]
    return "\n".join(lines) + "\n" if any(l.startswith("| ") and not l.startswith("| claim") for l in lines) else ""


def cost_table(data):
    """What each grid's runs cost on the machine that ran them: training CPU per run (evals.csv's last
    train_cpu_s), and where grid.py timed the processes (process_cpu.csv), their CPU in all."""
    lines = ["### What the grids cost", "",
             "Training CPU: each run's last train_cpu_s in evals.csv (evaluations excluded). Process CPU: grid.py's "
             "process_cpu.csv, a row per process (start-up, evaluations and checkpoints included), for the runs "
             "it timed.", "",
             "| grid | runs (finished) | budget | training CPU-min per finished run, median [min, max] | "
             "training core-hours, all runs so far | process core-hours (runs timed) |", "|---|---|---|---|---|---|"]
    for task in TASKS:
        runs = sorted(p for p in (data / task).iterdir() if (p / "evals.csv").exists()) if (data / task).is_dir() else []
        if not runs:
            continue
        runs = [r for r in runs if read_csv(r / "evals.csv")]  # not a run with no evaluation yet
        if not runs:
            continue
        train = np.array([read_csv(r / "evals.csv")["train_cpu_s"][-1] / 60 for r in runs])
        done = np.array([(r / "final.json").exists() for r in runs])
        timed = [processes["cpu_s"].sum() / 3600 for processes in map(timed_processes, runs) if processes]
        budgets = sorted({json.loads((r / "args.json").read_text())["total_steps"] for r in runs})
        per_run = (f"{np.median(train[done]):.1f} [{train[done].min():.1f}, {train[done].max():.1f}]"
                   if done.any() else "–")  # a cut-off run's CPU so far is not a run's cost
        timed_cell = f"{sum(timed):.1f} ({len(timed)})" if timed else "–"
        lines.append(f"| {task} | {len(runs)} ({done.sum()}) | {', '.join(f'{b:,}' for b in budgets)} | "
                     f"{per_run} | {train.sum() / 60:.1f} | {timed_cell} |")
    return "\n".join(lines) + "\n" if len(lines) > 6 else ""


def grid_outputs(task, folder, out, episode_axis=False, td_adaptive=None):
    """One task's figures (measure, evals, gamma) from the runs under `folder` into `out`; returns its
    tables as text ('' if it has no runs) and (eval scores, final gamma1) for the claims table.
    td_adaptive: the earlier Tetris grid's folder of Eq. 17 adaptive runs, drawn beside its T-step
    (mc) adaptive row."""
    runs, unfinished, critics = load_task(folder)
    if td_adaptive is not None:
        td = load_task(td_adaptive)
        if "adaptive" in td[0]:
            for ours, theirs in zip((runs, unfinished, critics), td):  # runs, unfinished, critic targets
                if "adaptive" in ours:
                    ours["adaptive_mc"] = ours.pop("adaptive")
                ours["adaptive_td"] = theirs["adaptive"]
    if not runs:
        print(f"{task}: no runs under {folder}, skipped")
        return "", None
    out.mkdir(parents=True, exist_ok=True)
    drawn, counts = drawn_runs(runs, unfinished)
    curve_figure(task, drawn, out, counts=counts)
    evals, finished = load_evals(folder, task), load_evals(folder, task, finished_only=True)
    # the one task whose runs take off at widely different steps: its figure and table mark when
    took_off = TOOK_OFF * best_mean(eval_scores(finished)) if task == "arm_continuing" and finished else None
    first = next((r for r in sorted(folder.iterdir()) if (r / "evals.csv").exists()), None)
    run_args = json.loads((first / "args.json").read_text()) if first else {}
    episodes, cap = run_args.get("eval_episodes"), run_args.get("eval_max_steps")
    if evals:
        running = {setting: set(by_seed) - set(finished.get(setting, {})) for setting, by_seed in evals.items()}
        drawn_evals, eval_counts = drawn_runs(evals, running)
        eval_figure(task, drawn_evals, out, counts=eval_counts, cap=cap, took_off=took_off)
    if episode_axis:
        curve_figure(task, drawn, out, episode_axis=True, counts=counts)
    gamma_figure(task, drawn, out)
    finals = final_gamma1(runs)
    for setting, by_seed in sorted(finals.items(), key=lambda kv: setting_order(kv[0])):
        print(f"{folder.name} {label(setting)}: final γ1 per seed {json.dumps(by_seed)}")
    shares = [x for x in (non_training_share(run) for run in sorted(folder.iterdir()) if folder.is_dir()) if x is not None]
    left_out = sum(map(len, evals.values())) - sum(map(len, finished.values()))
    text = table(task, drawn, finals, counts, critics)
    if finished:
        text += "\n" + eval_table(task, finished, shares, left_out, episodes, cap)
        if took_off is not None:
            text += "\n" + take_off_table(finished, took_off)
    finished_finals = {k: {seed: g for seed, g in by_seed.items() if seed in finished.get(k, {})}
                       for k, by_seed in finals.items()}  # the claims compare finished runs only
    return text, (eval_scores(finished), finished_finals) if finished else None


COPY = re.compile(r'(<!-- copied by make_figures\.py --readme from (\S+), "([^"]+)" -->\n)(.*?)(<!-- end of copy -->)', re.S)


def markdown_section(text, heading):
    """The lines under the heading named `heading` (any level), up to the next heading; None if absent."""
    lines = text.splitlines()
    starts = [i for i, line in enumerate(lines) if line.lstrip("#").strip() == heading and line.startswith("#")]
    if not starts:
        return None
    body = []
    for line in lines[starts[0] + 1:]:
        if line.startswith("#"):
            break
        body.append(line)
    return "\n".join(body).strip("\n") + "\n"


def sync_readme(text, root):
    """`text` with every marked block replaced by the section it names, read from the file under `root`
    (the repository): the README's tables are then the script's, word for word. Raises ValueError naming
    a block whose file or section is missing."""
    def copy(match):
        head, path, heading, _, tail = match.groups()
        source = root / path
        section = markdown_section(source.read_text(), heading) if source.exists() else None
        if section is None:
            raise ValueError(f'README block from {path}, "{heading}": no such section')
        return head + section + tail
    return COPY.sub(copy, text)


def main(argv=None):
    parser = argparse.ArgumentParser(description="Make the paper's figures and tables from committed run logs.")
    parser.add_argument("--data", type=Path, default=HERE / "data", help="folder with one sub-folder per task")
    parser.add_argument("--out", type=Path, default=HERE, help="where the PNGs and tables.md go")
    parser.add_argument("--episode-axis", action="store_true",
                        help="also draw Figures 8, 12, 14 against training episodes, as the paper (*_episodes.png)")
    parser.add_argument("--readme", type=Path, nargs="?", const=HERE.parent / "README.md", default=None,
                        help="then refresh the README's marked copies of tables.md and pilot.md sections "
                             "(default file: the repository's README.md)")
    args = parser.parse_args(argv)
    if args.readme and args.out.resolve() != HERE:
        parser.error("--readme copies the tables from figures/ itself, so it goes with the default --out")
    args.out.mkdir(parents=True, exist_ok=True)
    toy_figures(args.out)
    print(f"toy examples: crossover γ = {crossover_gamma():.6f} (closed form {(5 ** 0.5 - 1) / 2:.6f})")
    tables = ["# Tables 2-4: ours beside the paper's\n\nMade by `python figures/make_figures.py` from the logs under "
              "`figures/data/`.\n"]
    results = {}
    for task in TASKS:
        text, results[task] = grid_outputs(task, args.data / task, args.out, args.episode_axis)
        tables += [text] if text else []
    tables += [claims_table({task: found for task, found in results.items() if found}), cost_table(args.data)]
    earlier = [grid_outputs(task, args.data / "earlier" / task, args.out / "earlier", args.episode_axis,
                            args.data / "tetris_adaptive" if task == "tetris" else None)[0] for task in TASKS]
    if any(earlier):  # the grids of the code before issues 12-13, kept as their record
        (args.out / "earlier" / "tables.md").write_text("\n".join(
            ["# Tables 2-4 of the earlier grids", "", "Made by `python figures/make_figures.py` from "
             "`figures/data/earlier/`: the grids of the code before the Tetris learner search (the tanh MLP "
             "learner) and before SAC's δ of issue 11, at 3M placements and 60k steps.", "", *earlier]))
    groups = adaptive_groups(args.data)
    flips, orders = coin_flip_groups(groups), move_order_groups(groups)
    if flips:  # one panel per task: its grid where it has one, else its earlier runs
        coin_flip_figure(flips, args.out)
        move_order_figure(orders, args.out)
    grids = {title for title, _, folder in COIN_FLIP_GROUPS if folder in TASKS}
    for which, ours in ((" (the grids)", True), (" (earlier runs)", False)):  # tables.md: the grids first
        these_flips = [g for g in flips if (g[0] in grids) == ours]
        these_orders = [g for g in orders if (g[0] in grids) == ours]
        tables += [coin_flip_table(these_flips, which)] if these_flips else []
        tables += [move_order_table(these_orders, which)] if these_orders else []
    tables += [csweep_table(args.data), delta_table(args.data / "sac_delta")]
    (args.out / "tables.md").write_text("\n".join(t for t in tables if t))
    print(f"wrote figures and tables.md under {args.out}")
    tetris_search.main(["--data", str(args.data / "tetris_search"), "--out", str(args.out)])
    import pilot  # this folder; imported here because it reads runs with this module's helpers
    pilot.main(["--data", str(args.data), "--out", str(args.out)])
    if args.readme:
        try:
            args.readme.write_text(sync_readme(args.readme.read_text(), HERE.parent))
        except (OSError, ValueError) as error:
            raise SystemExit(f"make_figures.py: --readme: {error}")
        print(f"refreshed the copied tables in {args.readme}")


if __name__ == "__main__":
    main()
