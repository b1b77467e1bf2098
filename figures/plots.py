"""The figures of the grids: each task's measure against env steps (Figures 8, 12, 14, and their
evaluation episodes), γ against env steps (Figures 9, 13, 15), the meeting points against the
coin-flip null, and the order of Eq. 12's moves. Each figure function returns the path it wrote.
"""

import matplotlib
import matplotlib.colors
import matplotlib.patches

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from logs import final_gamma1  # noqa: E402  (this folder, as the imports below)
from stats import EVAL_LAST, NULL_DRAWS, TOOK_OFF, binned_by_step, bootstrap_ci  # noqa: E402
from stats import trailing_mean  # noqa: E402
from tasks import PAPER_MEETING, TASKS, label, setting_order  # noqa: E402


FIXED_COLORS = ["tab:blue", "tab:green", "tab:purple", "tab:brown", "tab:cyan", "tab:olive",
                "tab:pink", "tab:gray"]


def color(setting, settings=()):
    """One colour per setting: adaptive red (orange with Eq. 17 critics beside T-step ones),
    increasing black, and the fixed γ of `settings` (the task's) in distinct colours, in order of
    γ, so that neighbouring γ never share a hue."""
    if setting.startswith("adaptive"):
        return "tab:orange" if setting == "adaptive_td" else "tab:red"
    if setting == "increasing":
        return "black"
    fixed = sorted({s for s in settings if s.startswith("fixed")} | {setting},
                   key=lambda s: float(s[5:]))
    return FIXED_COLORS[fixed.index(setting) % len(FIXED_COLORS)]


def figure_title(file_name, task, what):
    """'Figure 8 (Tetris): what', the number from the file name, the task from its table's
    title."""
    return f"Figure {int(file_name[3:5])} ({TASKS[task][3].split(' (')[1].rstrip(')')}): {what}"


def measure(task, episodes):
    """The task's per-episode measure, as plotted in Fig. 8 / 12 / 14 (a compact run's: per
    block)."""
    if task == "tetris":
        return episodes["lines"]
    if task == "arm_episodic":
        if (episodes["weight"] != 1).any():
            raise ValueError("the episodic arm's success ratio needs every episode (its runs are "
                             "not compacted)")
        return trailing_mean(episodes["goal_reached"], 100)
    return episodes["paths"]


# the step axis of Figures 8, 12, 14: each seed's episodes averaged in 40 equal bins of steps
STEP_BINS = 40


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
        smoothing = ("each seed; trailing mean over 2% of its episodes (of its 10-update blocks if "
                     "compact)" if task != "arm_episodic" else "each seed")
        ax.set(xlabel="training episodes", ylabel=ylabel,
               title=figure_title(fig_name, task, smoothing))
    else:
        smoothing = ("mean over seeds, 95% band; each seed's episodes averaged in "
                     f"{STEP_BINS} bins of steps")
        ax.set(xlabel="env steps", ylabel=ylabel, title=figure_title(fig_name, task, smoothing))
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path = out / (fig_name.replace(".png", "_episodes.png") if episode_axis else fig_name)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def eval_figure(task, evals, out, counts, cap=None, took_off=None, references=None):
    """The task's measure in the greedy evaluations against env steps: each seed thin, the mean over
    seeds bold where every seed has an evaluation at that step (all seeds of a setting share a
    budget). counts: the legend's seed count per setting, as drawn_runs gives it."""
    fig, ax = plt.subplots(figsize=(8.5, 4))
    for setting in sorted(evals, key=setting_order):
        c, seeds = color(setting, evals), list(evals[setting].values())
        for steps, means in seeds:
            ax.plot(steps, means, color=c, lw=0.6, alpha=0.5)
        common = sorted(set.intersection(*[set(s.tolist()) for s, _ in seeds]))
        mean = [np.mean([m[list(s).index(x)] for s, m in seeds]) for x in common]
        ax.plot(common, mean, color=c, lw=2, marker=".",
                label=f"{label(setting)} ({counts[setting]})")
    end = max(steps[-1] for by_seed in evals.values() for steps, _ in by_seed.values())
    ax.axvspan((1 - EVAL_LAST) * end, end, color="0.9", zorder=0,
               label=f"eval score: last {EVAL_LAST:.0%} of steps")
    for (name, by_seed), style in zip((references or {}).items(), (":", "-.")):
        seeds = sorted(set().union(*evals.values()))  # the drawn seeds' evaluation episodes
        values = [by_seed[seed] for seed in seeds if seed in by_seed]
        if values:
            ax.axhline(np.mean(values), color="k", lw=1, ls=style,
                       label=f"{name}: {np.mean(values):.3g}")
    if took_off is not None:  # the take-off table's threshold
        ax.axhline(took_off, color="0.4", lw=0.8, ls="--",
                   label=f"took off: {TOOK_OFF:.0%} of the best mean ({took_off:.3g})")
    name = TASKS[task][0].replace(".png", "_eval.png")
    ylabel = {"tetris": "greedy lines per game",
              "arm_episodic": "success ratio (deterministic policy)",
              "arm_continuing": "paths per episode (deterministic policy)"}[task]
    if cap and task == "arm_continuing":
        ylabel = f"paths per episode, cut at {cap:,} steps\n(deterministic policy)"
    ax.set(xlabel="env steps", ylabel=ylabel)
    ax.set_title(f"{figure_title(TASKS[task][0], task, 'evaluation episodes')}: each seed thin, "
                 "mean bold, no smoothing", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(out / name, dpi=120)
    plt.close(fig)
    return out / name


def gamma_figure(task, runs, out):
    """γ1 (and γ2 of adaptive, dashed) against env steps on a log axis: each seed thin, the mean
    bold; adaptive's legend lists its final γ1 per seed."""
    fig, ax = plt.subplots(figsize=(8.5, 4))
    finals = final_gamma1(runs)
    for setting in sorted(runs, key=setting_order):
        c = color(setting, runs)
        series = [(up["global_step"], up["gamma1"], up["gamma2"])
                  for _, up in runs[setting].values()]
        for step, g1, g2 in series:
            ax.plot(step, g1, color=c, lw=0.5, alpha=0.5)
            if setting.startswith("adaptive"):
                ax.plot(step, g2, color=c, lw=0.5, alpha=0.5, ls="--")
        name = label(setting)
        if setting.startswith("adaptive"):
            name += " γ1, final per seed: " + ", ".join(f"{g:.3f}"
                                                         for g in finals[setting].values())
        length = min(len(s[0]) for s in series)
        ax.plot(series[0][0][:length], np.mean([s[1][:length] for s in series], axis=0), color=c,
                lw=2, label=name)
        if setting.startswith("adaptive"):
            ax.plot(series[0][0][:length], np.mean([s[2][:length] for s in series], axis=0),
                    color=c, lw=2, ls="--", label=f"{label(setting)} γ2")
    # the discounts meet within the first few percent of a run: a linear axis hides it
    ax.set_xscale("log")
    ax.set(xlabel="env steps (log scale)", ylabel="γ",
           title=figure_title(TASKS[task][2], task, "γ (thin: seeds, bold: mean)"))
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    # the legend's final γ1 list runs long
    fig.savefig(out / TASKS[task][2], dpi=120, bbox_inches="tight")
    plt.close(fig)
    return out / TASKS[task][2]


def coin_flip_figure(groups, out):
    """Each task's meeting points (its grid, else its earlier runs) against the coin-flip null's,
    pooled over its seeds, with the paper's meeting γ1."""
    # one panel per task: its grid, else its earlier runs
    main = [next(g for g in groups if g[1] == task and "sweep" not in g[0])
            for task in PAPER_MEETING if any(g[1] == task for g in groups)]
    fig, axes = plt.subplots(1, len(main), figsize=(3.2 * len(main), 3.2), squeeze=False,
                             sharey=False)
    for ax, (title, task, rows) in zip(axes[0], main):
        rows = [r for r in rows if r["null"] is not None]
        if not rows:
            continue
        pooled = np.concatenate([r["null"] for r in rows])
        ax.hist(pooled, bins=np.linspace(0.5, 0.99, 50), density=True, color="0.75", zorder=0,
                label="null")
        for i, r in enumerate(rows):
            ax.axvline(r["meeting"], color="tab:red", lw=1.2,
                       label="meeting γ1, each seed" if i == 0 else None)
        ax.axvline(PAPER_MEETING[task], color="black", ls="--", label="the paper's meeting γ1")
        ax.set(title=f"{title}, {len(rows)} seeds", xlabel="γ1 where γ1 meets γ2", yticks=[])
    handles, labels = [], []
    for ax in axes[0]:  # the first panel that drew something: a skipped one has no legend entries
        if not labels:
            handles, labels = ax.get_legend_handles_labels()
    labels = [f"coin-flip null: Eq. 12 replayed {NULL_DRAWS:,} times per run with its own σ and "
              "c, fair-coin signs" if name == "null" else name for name in labels]
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8, frameon=False)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    fig.savefig(out / "fig_null_meeting.png", dpi=120)
    plt.close(fig)
    return out / "fig_null_meeting.png"


def move_order_figure(groups, out):
    """One panel per group (each task's grid, else its earlier runs, and the earlier Tetris
    critics): a strip per seed of Eq. 12's moves in the order they came, gamma2 down blue, gamma1
    up red. None (and no stale figure left) if no group has moves."""
    path = out / "fig_move_order.png"
    titles = {g[0] for g in groups}
    wanted = ["Tetris", "Tetris, earlier learner, Eq. 17 critics (td)",
              "Tetris, earlier learner, T-step critics (mc)",
              "Episodic arm" if "Episodic arm" in titles else "Episodic arm (earlier δ)",
              "Continuing arm" if "Continuing arm" in titles else "Continuing arm (earlier δ)"]
    panels = [g for name in wanted for g in groups if g[0] == name]
    if not panels:
        path.unlink(missing_ok=True)  # no stale figure from other data
        return None
    cols = min(3, len(panels))
    rows_n = -(-len(panels) // cols)
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 2.4 * rows_n + 0.6),
                             squeeze=False)
    colours = matplotlib.colors.ListedColormap(["tab:blue", "tab:red"])
    for ax, (title, _, rows) in zip(axes.flat, panels):
        rows = sorted(rows, key=lambda r: r["seed"])
        strips = np.full((len(rows), max(len(r["moves"]) for r in rows)), np.nan)
        for i, r in enumerate(rows):
            strips[i, :len(r["moves"])] = r["moves"]
        ax.imshow(strips, aspect="auto", cmap=colours, vmin=0, vmax=1,
                  interpolation="nearest")
        ax.set(title=title, xlabel="moves of Eq. 12, in order", yticks=range(len(rows)),
               yticklabels=[f"seed {r['seed']}" for r in rows])
        ax.title.set_fontsize(9)
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    handles = [matplotlib.patches.Patch(color="tab:blue",
                                        label="γ2 moved down: mean A(γ1) > mean A(γ2)"),
               matplotlib.patches.Patch(color="tab:red",
                                        label="γ1 moved up: mean A(γ1) < mean A(γ2)")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=8, frameon=False)
    fig.suptitle("Eq. 12's moves in the order they came, one strip per seed (no smoothing)",
                 fontsize=10)
    height = 2.4 * rows_n + 0.6
    fig.tight_layout(rect=(0, 0.35 / height, 1, 1 - 0.3 / height))
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
