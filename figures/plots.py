"""The figures of the grids: each task's measure against env steps (Figures 8, 12, 14, and their
evaluation episodes), γ against env steps (Figures 9, 13, 15), the meeting points against the
coin-flip null, the order of Eq. 12's moves, and each adaptive seed's eval score against where its
γ1 met. Each figure function returns the path it wrote.
"""

import matplotlib
import matplotlib.colors
import matplotlib.patches
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from logs import REFERENCES  # noqa: E402  (this folder, as the imports below)
from stats import EVAL_LAST, NULL_DRAWS, TOOK_OFF, binned_by_step, bootstrap_ci  # noqa: E402
from stats import eval_scores, slope_interval, t_interval, trailing_mean  # noqa: E402
from tasks import PAPER_MEETING, STEP_UNITS, TASKS, label, setting_order  # noqa: E402


# One colour per γ in every figure, whatever settings the figure has: every γ of the grids; a
# grid's neighbouring γ (0.85 and 0.9 in Figure 14) apart in hue. Red, orange and black are the
# adaptive and increasing settings', greys the reference controllers'.
GAMMA_COLORS = {0.5: "tab:blue", 0.7: "tab:green", 0.75: "tab:olive", 0.8: "tab:cyan",
                0.85: "tab:pink", 0.9: "tab:purple", 0.98: "goldenrod", 0.99: "tab:brown"}
SETTING_COLORS = {"adaptive": "tab:red", "adaptive_mc": "tab:red", "adaptive_td": "tab:orange",
                  "increasing": "black"}
# a γ outside GAMMA_COLORS: its place between 0.5 and 1 on this colour map
OTHER_GAMMAS = matplotlib.colormaps["viridis"]
# the arm's reference controllers (logs.REFERENCES) on the eval panels
REFERENCE_STYLES = {"straight_line": dict(color="slategray", ls=":", lw=1.5),
                    "grid_planner": dict(color="darkslategray", ls="-.", lw=1.2)}
TOOK_OFF_STYLE = dict(color="0.55", ls="--", lw=0.8)


def color(setting, settings=()):
    """A setting's colour, the same in every figure: adaptive red (orange for Eq. 17 critics beside
    T-step ones), increasing black, a fixed γ its colour in GAMMA_COLORS. `settings` (the others in
    the figure) is not used: a colour never depends on them."""
    if setting in SETTING_COLORS:
        return SETTING_COLORS[setting]
    gamma = float(setting[5:])
    if gamma in GAMMA_COLORS:
        return GAMMA_COLORS[gamma]
    place = min(1.0, max(0.0, (gamma - 0.5) / 0.5))
    return matplotlib.colors.to_hex(OTHER_GAMMAS(place))


def style(setting):
    """A setting's line in every figure (its colour, width, dashes, layer and eval marker): adaptive
    thickest and on top, increasing dashed with square markers, a fixed γ solid with dots."""
    if setting.startswith("adaptive"):
        return dict(color=color(setting), lw=2.6, ls="-", zorder=5, marker="o")
    if setting == "increasing":
        return dict(color=color(setting), lw=1.8, ls="--", zorder=4, marker="s")
    return dict(color=color(setting), lw=1.6, ls="-", zorder=3, marker=".")


def line_style(setting):
    """style() without the marker: the lines of the training and γ figures."""
    found = style(setting)
    del found["marker"]
    return found


def step_axis(ax, task, log=False):
    """Name the x axis in the task's unit (placements for Tetris, env steps for the arm), ticks as
    2M or 20k; on a log axis (called after plotting) 1, 2 and 5 of each power of 10 where it spans
    under two."""
    if not log:
        ax.set_xlabel(STEP_UNITS[task])
        ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(step_label))
        return
    ax.set_xscale("log")
    ax.set_xlabel(f"{STEP_UNITS[task]} (log scale)")
    low, high = ax.get_xlim()
    if high / low < 100:
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.xaxis.set_major_formatter(matplotlib.ticker.FuncFormatter(step_label))
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())


def step_label(steps, _position=None):
    """'0', '20k', '2M', '1.5M'."""
    if steps == 0:
        return "0"
    if abs(steps) >= 1e6:
        return f"{steps / 1e6:g}M"
    return f"{steps / 1e3:g}k"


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
        line = line_style(setting)
        name = f"{label(setting)} ({counts[setting]})"
        if episode_axis:
            for i, (ep, _) in enumerate(runs[setting].values()):
                y = measure(task, ep)
                window = max(1, len(y) // 50) if task != "arm_episodic" else 1
                ax.plot(np.cumsum(ep["weight"]), trailing_mean(y, window),
                        **dict(line, lw=0.8), label=name if i == 0 else None)
            continue
        last = max(float(up["global_step"][-1]) for _, up in runs[setting].values())
        edges = np.linspace(0, last, STEP_BINS + 1)
        edges[-1] = np.nextafter(last, np.inf)  # the last episode falls in the last bin
        stack = np.stack([binned_by_step(ep["global_step"], measure(task, ep), edges, ep["weight"])
                          for ep, _ in runs[setting].values()])
        x = (edges[:-1] + edges[1:]) / 2
        keep = ~np.isnan(stack).any(axis=0)
        ax.plot(x[keep], stack[:, keep].mean(axis=0), **line, label=name)
        if len(stack) > 1 and keep.any():
            low, high = bootstrap_ci(stack[:, keep])
            ax.fill_between(x[keep], low, high, color=line["color"], alpha=0.2, lw=0, zorder=1)
    fig_name, ylabel, _, _ = TASKS[task]
    if episode_axis:
        smoothing = ("each seed; trailing mean over 2% of its episodes (of its 10-update blocks if "
                     "compact)" if task != "arm_episodic" else "each seed")
        ax.set(xlabel="training episodes", ylabel=ylabel,
               title=figure_title(fig_name, task, smoothing))
    else:
        smoothing = (f"mean over seeds, 95% bootstrap band; each seed in {STEP_BINS} bins of "
                     f"{STEP_UNITS[task]}")
        step_axis(ax, task)
        ax.set(ylabel=ylabel, title=figure_title(fig_name, task, smoothing))
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    path = out / (fig_name.replace(".png", "_episodes.png") if episode_axis else fig_name)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def seed_curves(by_seed):
    """(steps, seeds' values (S, L), mean, low, high) of one setting's evaluations at the steps
    where every seed has one: the mean over seeds and its 95% Student t interval, the interval of
    the eval tables (low = high = mean with one seed)."""
    seeds = list(by_seed.values())
    steps = np.array(sorted(set.intersection(*[set(s.tolist()) for s, _ in seeds])))
    stack = np.array([[means[list(s).index(x)] for x in steps] for s, means in seeds])
    mean = stack.mean(axis=0)
    if len(stack) < 2:
        return steps, stack, mean, mean, mean
    low, high = t_interval(stack)
    return steps, stack, mean, low, high


def zoomed_range(values, lines):
    """(bottom, top, lines within) of an eval panel's y axis: `values` (what the eval scores rest
    on) and those of `lines` ({name: level}: reference lines, the take-off threshold) within one
    span of them, with 8% margins; an axis that would start within 20% of its top from 0 starts
    at 0."""
    low, high = min(values), max(values)
    span = high - low
    within = {name: level for name, level in lines.items()
              if low - span <= level <= high + span}
    low = min([low] + list(within.values()))
    high = max([high] + list(within.values()))
    margin = 0.08 * (high - low)
    if margin == 0:
        margin = 0.05 * abs(high) + 0.01
    bottom = low - margin
    top = high + margin
    if bottom < 0.2 * top:
        bottom = min(bottom, -margin)
    return bottom, top, within


def overlaps(curves, height):
    """{setting: the other settings whose mean stays within 1.5% of the axis height of its own at
    every evaluation both have}: lines a reader could not tell apart."""
    found = {setting: [] for setting in curves}
    for setting, (steps, _, mean, _, _) in curves.items():
        for other, (other_steps, _, other_mean, _, _) in curves.items():
            shared = np.intersect1d(steps, other_steps)
            if other == setting or not len(shared):
                continue
            gap = np.abs(mean[np.isin(steps, shared)] - other_mean[np.isin(other_steps, shared)])
            if gap.max() <= 0.015 * height:
                found[setting].append(other)
    return found


def eval_figure(task, evals, out, counts, cap=None, took_off=None, references=None):
    """The task's measure in the greedy evaluations against env steps: each setting's mean over
    seeds where every seed has an evaluation (all seeds of a setting share a budget), each seed
    faint, no smoothing; over the eval scores' last 20% of steps a band, the 95% t interval over
    seeds at each evaluation. A narrow panel beside it: each setting's eval score, mean and 95% t
    CI, as the eval table gives them. The y axis spans those bands and bars and the reference lines
    near them (zoomed_range); a line beyond it is named in the legend. counts: the legend's seed
    count per setting, as drawn_runs gives it."""
    fig, (ax, side) = plt.subplots(1, 2, figsize=(10.5, 4.6), sharey=True,
                                   gridspec_kw=dict(width_ratios=[5, 1.2]))
    curves = {setting: seed_curves(evals[setting]) for setting in sorted(evals, key=setting_order)}
    end = max(steps[-1] for by_seed in evals.values() for steps, _ in by_seed.values())
    window_start = (1 - EVAL_LAST) * end
    scores = eval_scores(evals)
    bars = {}
    for setting, values in scores.items():
        if len(values) > 1:
            bars[setting] = t_interval(values)
        else:
            bars[setting] = (values[0], values[0])
    shown = []
    for setting, (steps, _, mean, low, high) in curves.items():
        inside = steps > window_start
        shown += list(mean[inside]) + list(low[inside]) + list(high[inside]) + list(bars[setting])
    seeds = sorted(set().union(*evals.values()))  # the drawn seeds' evaluation episodes
    levels = {}
    for name, by_seed in (references or {}).items():
        values = [by_seed[seed] for seed in seeds if seed in by_seed]
        if values:
            levels[name] = float(np.mean(values))
    lines = dict(levels)
    if took_off is not None:
        lines["took off"] = took_off
    bottom, top, within = zoomed_range(shown, lines)
    close = overlaps(curves, top - bottom)
    for place, (setting, (steps, stack, mean, low, high)) in enumerate(curves.items()):
        line = style(setting)
        for values in stack:
            ax.plot(steps, values, color=line["color"], lw=0.5, alpha=0.3, zorder=1)
        inside = steps > window_start
        if len(stack) > 1:
            ax.fill_between(steps[inside], low[inside], high[inside], color=line["color"],
                            alpha=0.15, lw=0, zorder=2)
        name = f"{label(setting)} ({counts[setting]}"
        if close[setting]:
            name += "; overlaps " + ", ".join(label(other) for other in close[setting])
        ax.plot(steps, mean, **line, ms=4, label=name + ")")
        low_bar, high_bar = bars[setting]
        score = np.mean(scores[setting])
        side.errorbar(place, score, yerr=[[score - low_bar], [high_bar - score]],
                      color=line["color"], marker=line["marker"], ms=6, capsize=3, lw=1.4,
                      zorder=line["zorder"])
    side.set_xticks(range(len(curves)), [label(setting) for setting in curves], rotation=90,
                    fontsize=7)
    side.set_xlim(-0.7, len(curves) - 0.3)
    side.set_title("eval score:\nmean, 95% t CI", fontsize=8)
    ax.axvspan(window_start, end, color="0.92", zorder=0,
               label=f"eval score: last {EVAL_LAST:.0%} of {STEP_UNITS[task]}")
    controllers = {REFERENCES[key]: key for key in REFERENCES}
    for name, level in levels.items():
        line = REFERENCE_STYLES[controllers[name]]
        if name in within:
            ax.axhline(level, **line, zorder=2.5, label=f"{name}: {level:.3g}")
            side.axhline(level, **line, zorder=2.5)
            continue
        # only its legend entry: drawing it would squash the settings' differences
        where = "above"
        if level < bottom:
            where = "below"
        ax.plot([], [], **line, label=f"{name}: {level:.3g}, {where} the axis")
    if took_off is not None:  # the take-off table's threshold
        name = f"took off: {TOOK_OFF:.0%} of the best mean ({took_off:.3g})"
        if "took off" not in within:
            name += ", off the axis"
        ax.axhline(took_off, **TOOK_OFF_STYLE, zorder=2.5, label=name)
    ax.set_ylim(bottom, top)
    name = TASKS[task][0].replace(".png", "_eval.png")
    ylabel = {"tetris": "greedy lines per game",
              "arm_episodic": "success ratio (deterministic policy)",
              "arm_continuing": "paths per episode (deterministic policy)"}[task]
    if cap and task == "arm_continuing":
        ylabel = f"paths per episode, cut at {cap:,} steps\n(deterministic policy)"
    step_axis(ax, task)
    ax.set_ylabel(ylabel)
    zoom = (f"y axis: the bands and eval scores of the last {EVAL_LAST:.0%} of "
            f"{STEP_UNITS[task]} and the reference lines near them")
    if bottom > 0:
        zoom += f"; it starts at {bottom:.3g}, not 0 (earlier evaluations run below it)"
    fig.suptitle(f"{figure_title(TASKS[task][0], task, 'greedy evaluations')}: mean over seeds "
                 "(seeds faint, no smoothing); band: its 95% t interval over seeds at each "
                 f"evaluation of the eval score's window\n{zoom}", x=0.01, ha="left", fontsize=8)
    handles, names = ax.get_legend_handles_labels()
    side.legend(handles, names, fontsize=7, loc="upper left", bbox_to_anchor=(1.08, 1.0))
    fig.tight_layout()
    fig.savefig(out / name, dpi=120)
    plt.close(fig)
    return out / name


def gamma_figure(task, runs, out):
    """γ1 (and γ2 of adaptive, dashed) against env steps on a log axis: each seed thin, the mean
    bold; adaptive's γ1 mean thickest, with its 95% bootstrap band over seeds and its final value
    at the right, and each fixed γ thin on top of it, so that one near the meeting point shows."""
    fig, ax = plt.subplots(figsize=(8.5, 4))
    for setting in sorted(runs, key=setting_order):
        line = line_style(setting)
        adaptive = setting.startswith("adaptive")
        if setting.startswith("fixed"):
            line.update(lw=1.2, zorder=6)
        series = [(up["global_step"], up["gamma1"], up["gamma2"])
                  for _, up in runs[setting].values()]
        for step, g1, g2 in series:
            ax.plot(step, g1, color=line["color"], lw=0.5, alpha=0.5, zorder=1)
            if adaptive:
                ax.plot(step, g2, color=line["color"], lw=0.5, alpha=0.5, ls="--", zorder=1)
        name = label(setting)
        length = min(len(s[0]) for s in series)
        steps = series[0][0][:length]
        gamma1 = np.array([s[1][:length] for s in series])
        mean = gamma1.mean(axis=0)
        if adaptive:
            name += f" γ1: mean, 95% band over seeds (final {mean[-1]:.3f})"
            if len(gamma1) > 1:
                low, high = bootstrap_ci(gamma1)
                ax.fill_between(steps, low, high, color=line["color"], alpha=0.25, lw=0, zorder=1)
            ax.annotate(f"{mean[-1]:.3f}", (steps[-1], mean[-1]), xytext=(6, 0),
                        textcoords="offset points", va="center", fontsize=7,
                        color=line["color"], annotation_clip=False)
        ax.plot(steps, mean, **line, label=name)
        if adaptive:
            ax.plot(steps, np.mean([s[2][:length] for s in series], axis=0),
                    **dict(line, ls="--", lw=2), label=f"{label(setting)} γ2")
    # the discounts meet within the first few percent of a run: a linear axis hides it
    step_axis(ax, task, log=True)
    table = TASKS[task][3].split(" (")[0]
    ax.set(ylabel="γ", title=figure_title(TASKS[task][2], task,
                                          f"γ (thin: seeds, bold: mean; final γ1 per seed in "
                                          f"{table})"))
    ax.title.set_fontsize(9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.04, 1.0))
    fig.tight_layout()
    fig.savefig(out / TASKS[task][2], dpi=120)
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


# the y label of each task's eval score (a run's mean over its last 20% of evaluations)
EVAL_LABELS = {"tetris": "eval score: greedy lines per game", "arm_episodic":
               "eval score: greedy success ratio", "arm_continuing": "eval score: greedy paths"}


def meeting_figure(results, out):
    """One panel per task: each finished adaptive seed's eval score against its final γ1 (where γ1
    met γ2), the least-squares line through them, and each fixed γ's mean eval score and t CI over
    seeds drawn at its γ. results: {task: ({setting: {seed: score}}, {setting: {seed: γ1}})}.
    None if no task has 2 adaptive seeds."""
    path = out / "fig_meeting_score.png"
    tasks = [task for task, found in results.items()
             if found and len(found[0].get("adaptive", {})) >= 2]
    if not tasks:
        path.unlink(missing_ok=True)
        return None
    fig, axes = plt.subplots(1, len(tasks), figsize=(4.6 * len(tasks), 5.0), squeeze=False)
    for ax, task in zip(axes[0], tasks):
        scores, finals = results[task]
        seeds = sorted(scores["adaptive"])
        met = np.array([finals["adaptive"][seed] for seed in seeds])
        score = np.array([scores["adaptive"][seed] for seed in seeds])
        for setting in sorted((k for k in scores if k.startswith("fixed")), key=setting_order):
            values = list(scores[setting].values())
            gamma = float(setting[5:])
            low, high = t_interval(values) if len(values) > 1 else (np.mean(values),) * 2
            ax.errorbar(gamma, np.mean(values), yerr=[[np.mean(values) - low],
                                                      [high - np.mean(values)]],
                        color=color(setting), marker="s", ms=5, capsize=3, lw=1.2,
                        label=f"{label(setting)}: mean, t CI")
        ax.scatter(met, score, color=color("adaptive"), zorder=5, s=22,
                   label="adaptive, each seed")
        for seed, x, y in zip(seeds, met, score):
            ax.annotate(f"s{seed}", (x, y), textcoords="offset points", xytext=(3, 3),
                        fontsize=6, color=color("adaptive"))
        slope, intercept, t_ci, _, r = slope_interval(met, score)
        if not np.isnan(slope):  # the seeds met at more than one γ1
            xs = np.linspace(met.min(), met.max(), 2)
            slope_text = f"slope {slope / 100:+.3g} per +0.01 of γ1"
            if t_ci is not None:
                slope_text += f" [{t_ci[0] / 100:+.3g}, {t_ci[1] / 100:+.3g}], r = {r:.2f}"
            ax.plot(xs, slope * xs + intercept, color=color("adaptive"), lw=1, ls="--",
                    label=slope_text)
        ax.axvline(PAPER_MEETING[task], color="black", ls=":", lw=1,
                   label="the paper's meeting γ1")
        ax.set(title=f"{TASKS[task][3]}, adaptive {len(seeds)} seeds", xlabel="final γ1 "
               "(adaptive: where it met γ2); γ (fixed)", ylabel=EVAL_LABELS[task])
        ax.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    # two lines, so the title fits over a single panel too
    fig.suptitle("Does where γ1 meets decide how adaptive does?\nEval score against the meeting γ1",
                 fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
