"""The figures of the grids: each task's measure against env steps (Figures 8, 12, 14, and their
evaluation episodes), γ against env steps (Figures 9, 13, 15), the meeting points against the
coin-flip null, the order of Eq. 12's moves, and each adaptive seed's eval score against where its
γ1 met. Each figure function returns the path it wrote.
"""

import textwrap

import matplotlib
import matplotlib.colors
import matplotlib.lines
import matplotlib.patches
import matplotlib.ticker
import matplotlib.transforms

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from logs import REFERENCES  # noqa: E402  (this folder, as the imports below)
from stats import EVAL_LAST, LAST_FRACTION, NULL_DRAWS, TOOK_OFF, binned_by_step  # noqa: E402
from stats import bootstrap_ci, eval_scores, slope_interval, t_interval  # noqa: E402
from stats import trailing_mean, training_score  # noqa: E402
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


def binned_curves(task, by_seed):
    """(bin centres, each seed's measure (S, STEP_BINS)) of one setting: each seed's episodes
    averaged in STEP_BINS equal bins of steps up to the setting's longest run (NaN before a
    seed's first episode), so that no seed is cut short."""
    last = max(float(up["global_step"][-1]) for _, up in by_seed.values())
    edges = np.linspace(0, last, STEP_BINS + 1)
    edges[-1] = np.nextafter(last, np.inf)  # the last episode falls in the last bin
    stack = np.stack([binned_by_step(ep["global_step"], measure(task, ep), edges, ep["weight"])
                      for ep, _ in by_seed.values()])
    return (edges[:-1] + edges[1:]) / 2, stack


def episode_curves(task, by_seed):
    """[(episodes, measure)] of each seed against its own episode count, the paper's axis: a
    trailing mean over 2% of its episodes (the episodic arm's ratio is one already)."""
    curves = []
    for ep, _ in by_seed.values():
        y = measure(task, ep)
        window = max(1, len(y) // 50) if task != "arm_episodic" else 1
        curves.append((np.cumsum(ep["weight"]), trailing_mean(y, window)))
    return curves


def training_interval(task, values):
    """(low, high) of a setting's training score: the training table's 95% bootstrap CI over
    seeds, clipped to what the measure can take; the one seed's score with one seed."""
    if len(values) < 2:
        return float(values[0]), float(values[0])
    low, high = clip_to_measure(task, bootstrap_ci(values))
    return float(low), float(high)


def curve_figure(task, runs, out, counts, episode_axis=False):
    """The task's measure in training against env steps (default), a panel per setting on shared
    axes (setting_panels): each seed faint, binned on one step grid up to the setting's longest
    run (no seed cut short), the mean over seeds bold with its 95% bootstrap band over seeds,
    clipped to what the measure can take, the first adaptive setting's mean faint in the
    others' panels. With episode_axis, the paper's axis: each seed against its own episode
    count (episode_curves), no mean. The last panel: each seed's score in the training table,
    and each setting's mean and bootstrap CI as the table gives them. The y axis holds every
    seed's curve and every band and bar. counts: each setting's seed count, as drawn_runs gives
    it."""
    settings = sorted(runs, key=setting_order)
    fig_name, ylabel, _, table = TASKS[task]
    curves = {}
    shown = []
    for setting in settings:
        if episode_axis:
            curves[setting] = episode_curves(task, runs[setting])
            shown += [float(v) for _, y in curves[setting] for v in y]
            continue
        x, stack = binned_curves(task, runs[setting])
        keep = ~np.isnan(stack).any(axis=0)
        mean = stack[:, keep].mean(axis=0)
        band = None
        if len(stack) > 1 and keep.any():
            band = clip_to_measure(task, np.array(bootstrap_ci(stack[:, keep])))
            shown += [float(v) for v in band.ravel()]
        curves[setting] = (x, stack, x[keep], mean, band)
        shown += [float(v) for v in stack[~np.isnan(stack)]]
    scores = {setting: [training_score(task, ep) for ep, _ in runs[setting].values()]
              for setting in settings}
    bars = {setting: training_interval(task, scores[setting]) for setting in settings}
    shown += [v for values in scores.values() for v in values]
    shown += [v for bar in bars.values() for v in bar]
    bottom, top, _ = zoomed_range(shown, {})
    if episode_axis:
        end = max(float(x[-1]) for found in curves.values() for x, _ in found)
    else:
        end = max(float(found[0][-1]) for found in curves.values())
    fig, panels, side = setting_panels(settings)
    adaptive = next((s for s in settings if s.startswith("adaptive")), None)
    for ax, setting in zip(panels, settings):
        line = line_style(setting)
        if episode_axis:
            for x, y in curves[setting]:
                ax.plot(x, y, color=line["color"], lw=0.8, zorder=3)
        else:
            x, stack, kept, mean, band = curves[setting]
            for values in stack:
                ax.plot(x, values, color=line["color"], lw=0.6, alpha=0.35, zorder=1)
            if band is not None:
                ax.fill_between(kept, band[0], band[1], color=line["color"], alpha=0.25, lw=0,
                                zorder=2)
            if adaptive and setting != adaptive:
                ax.plot(curves[adaptive][2], curves[adaptive][3], color=color(adaptive),
                        lw=1.3, alpha=0.4, zorder=2.2)
            ax.plot(kept, mean, **dict(line, lw=min(line["lw"], 2.2)))
        setting_axes(ax, task, setting, counts, end, (bottom, top), episode_axis)
    what = ("final success ratio (last 100 episodes)" if task == "arm_episodic"
            else f"average over its last {LAST_FRACTION:.0%} of episodes")
    score_panel(side, settings, scores, bars, f"{table.split(' (')[0]}: each seed (○),\n"
                "mean and 95% bootstrap CI")
    side.set_ylim(bottom, top)
    if adaptive and len(settings) > 1 and not episode_axis:
        handle = matplotlib.lines.Line2D([], [], color=color(adaptive), lw=1.3, alpha=0.4,
                                         label=f"{label(adaptive)}: its mean, faint in the "
                                         "other panels")
        fig.legend(handles=[handle], loc="outside lower center", fontsize=9, frameon=False)
    fig.supylabel(ylabel, fontsize=9.5)
    if episode_axis:
        drawn = ("each seed against its own episodes, a trailing mean over 2% of them (of its "
                 "10-update blocks if compact)" if task != "arm_episodic" else
                 "each seed against its own episodes")
    else:
        drawn = (f"each seed faint (its episodes in {STEP_BINS} bins of {STEP_UNITS[task]}), "
                 "the mean over seeds bold; band: the 95% bootstrap interval over seeds, "
                 f"{CLIP_NOTES[task]}")
    caption = (f"{figure_title(fig_name, task, 'training')}, a panel per setting on the same "
               f"axes: {drawn}. Last panel: each seed's {what}, the mean and its 95% bootstrap "
               f"CI over seeds ({table.split(' (')[0]}). The y axis holds every seed's curve.")
    set_caption(fig, caption)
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


# What each task's measure can take, (lowest, highest), None where it has no bound: a t interval
# is symmetric, so over seeds that differ widely near a bound it reaches past it.
MEASURE_BOUNDS = {"tetris": (0.0, None), "arm_episodic": (0.0, 1.0),
                  "arm_continuing": (0.0, None)}
# the captions' words for that clipping
CLIP_NOTES = {"tetris": "clipped at 0 (lines cannot be negative)",
              "arm_episodic": "clipped to [0, 1] (a success ratio)",
              "arm_continuing": "clipped at 0 (paths cannot be negative)"}


def clip_to_measure(task, values):
    """`values` (an interval's ends) clipped to what the task's measure can take."""
    low, high = MEASURE_BOUNDS[task]
    return np.clip(values, low, high)


def score_interval(task, values):
    """(low, high) of a setting's eval score: the eval table's 95% t CI over its seeds (with 5
    seeds a bootstrap would cover about 85%), clipped to what the measure can take; the one
    seed's score with one seed."""
    if len(values) < 2:
        return float(values[0]), float(values[0])
    low, high = clip_to_measure(task, t_interval(values))
    return float(low), float(high)


def zoomed_range(values, lines):
    """(bottom, top, lines within) of an eval figure's y axis: every one of `values` (each seed's
    evaluations and eval score, the bands and bars) and those of `lines` ({name: level}: reference
    lines, the take-off threshold) within one span of them, with 8% margins; an axis that would
    start within 20% of its top from 0 starts at 0. A line farther out is left off: drawing it
    would squash the settings' differences."""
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


def eval_values(evals):
    """(inside, before): every seed's evaluations in its eval score's window (its last 20% of
    steps: the values an eval figure's y axis must hold, each seed's score a mean of them) and
    those before it."""
    inside = []
    before = []
    for by_seed in evals.values():
        for steps, means in by_seed.values():
            window = steps > (1 - EVAL_LAST) * steps[-1]
            inside += [float(value) for value in means[window]]
            before += [float(value) for value in means[~window]]
    return inside, before


def fill_to_width(fig, text, chars_per_inch=14.5):
    """`text` wrapped so that its lines fit the figure's width: about 14.5 characters of 9 pt
    text to an inch (12 of 11 pt)."""
    return textwrap.fill(text, int(chars_per_inch * fig.get_size_inches()[0]))


def set_caption(fig, caption):
    """The caption of a training or eval figure: 9 pt, left-aligned above its panels, wrapped to
    the figure's width."""
    fig.suptitle(fill_to_width(fig, caption), x=0.01, ha="left", fontsize=9)


def eval_grid(settings):
    """(rows, columns) of a training or eval figure: a panel per setting and one for the scores,
    in two rows from four panels on."""
    cells = len(settings) + 1
    rows = 1 if cells <= 3 else 2
    return rows, -(-cells // rows)


def seed_offsets(values):
    """x offsets of a setting's seed dots left of its bar: by rank, in three columns, so that
    seeds with close scores stand side by side."""
    ranks = np.argsort(np.argsort(values, kind="stable"), kind="stable")
    return -0.22 + 0.09 * (ranks % 3 - 1)


def setting_panels(settings):
    """(figure, a panel per setting, the last panel) of the small multiples of the training and
    eval figures: eval_grid's layout, the cells between the settings' and the last hidden."""
    rows, cols = eval_grid(settings)
    fig, axes = plt.subplots(rows, cols, figsize=(max(7.0, 2.45 * cols), 2.35 * rows + 1.9),
                             squeeze=False, layout="constrained")
    panels = list(axes.flat)
    for ax in panels[len(settings):-1]:
        ax.set_visible(False)
    # bottom right: its tick labels on the right take no room between panels
    return fig, panels[:len(settings)], panels[-1]


def setting_axes(ax, task, setting, counts, end, limits, episode_axis=False):
    """A setting's panel: its name and seed count as title in its colour, the step axis (or
    training episodes) to `end`, the shared y `limits`, y tick labels in the first column only."""
    ax.set_title(f"{label(setting)} ({counts[setting]})", color=color(setting), fontsize=9.5)
    step_axis(ax, task)
    ax.set_xlabel("training episodes" if episode_axis else STEP_UNITS[task], fontsize=8.5)
    ax.set_xlim(0, end * 1.02)
    ax.set_ylim(*limits)  # the same axes in every panel
    ax.tick_params(labelsize=8.5, labelleft=ax.get_subplotspec().is_first_col())


def score_panel(side, settings, scores, bars, title):
    """The last panel: each seed's score as a hollow dot (seed_offsets), beside each setting's
    mean and its interval `bars` ({setting: (low, high)}), a column per setting."""
    for place, setting in enumerate(settings):
        line = style(setting)
        values = np.array(scores[setting])
        side.scatter(place + seed_offsets(values), values, s=14, facecolors="none",
                     edgecolors=line["color"], lw=0.9, zorder=4)
        score = values.mean()
        low_bar, high_bar = bars[setting]
        side.errorbar(place + 0.18, score, yerr=[[score - low_bar], [high_bar - score]],
                      color=line["color"], marker=line["marker"], ms=5, capsize=3, lw=1.4,
                      zorder=line["zorder"])
    side.set_xticks(range(len(settings)), [label(setting) for setting in settings],
                    rotation=90, fontsize=8.5)
    side.set_xlim(-0.6, len(settings) - 0.4)
    side.set_title(title, fontsize=9.5)
    side.yaxis.tick_right()  # on the left it would push the panels of its column apart
    side.tick_params(axis="y", labelsize=8.5)


def eval_figure(task, evals, out, counts, cap=None, took_off=None, references=None):
    """The task's measure in the greedy evaluations against env steps, a panel per setting on
    shared axes: each seed faint, the mean over seeds bold (at the steps every seed has, no
    smoothing), over the eval score's window (its last 20% of steps) a band, the 95% t interval
    over seeds clipped to what the measure can take; the first adaptive setting's mean faint in
    the others' panels; the reference lines. The last panel: each seed's eval score, and each
    setting's mean and t CI as the eval table gives them (clipped likewise). The y axis holds
    every seed's evaluations in its eval score's window, every band and bar and the reference
    lines near them (zoomed_range); the caption counts earlier evaluations beyond it, the legend
    names a line beyond it. counts: each setting's seed count, as drawn_runs gives it."""
    settings = sorted(evals, key=setting_order)
    curves = {setting: seed_curves(evals[setting]) for setting in settings}
    end = max(steps[-1] for by_seed in evals.values() for steps, _ in by_seed.values())
    window_start = (1 - EVAL_LAST) * end
    scores = eval_scores(evals)
    bars = {setting: score_interval(task, scores[setting]) for setting in settings}
    bands = {}
    for setting, (steps, _, _, low, high) in curves.items():
        inside = steps > window_start
        bands[setting] = (steps[inside], clip_to_measure(task, low[inside]),
                          clip_to_measure(task, high[inside]))
    shown, before = eval_values(evals)
    shown += [v for bar in bars.values() for v in bar]
    shown += [float(v) for _, low, high in bands.values() for v in np.concatenate([low, high])]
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
    below = sum(value < bottom for value in before)
    above = sum(value > top for value in before)
    controllers = {REFERENCES[key]: key for key in REFERENCES}
    fig, panels, side = setting_panels(settings)
    adaptive = next((s for s in settings if s.startswith("adaptive")), None)

    def level_lines(ax):
        """The reference lines and the take-off threshold within the axis."""
        for name, level in levels.items():
            if name in within:
                ax.axhline(level, **REFERENCE_STYLES[controllers[name]], zorder=2.5)
        if took_off is not None and "took off" in within:
            ax.axhline(took_off, **TOOK_OFF_STYLE, zorder=2.5)

    for ax, setting in zip(panels, settings):
        steps, stack, mean, _, _ = curves[setting]
        line = style(setting)
        ax.axvspan(window_start, end, color="0.92", zorder=0)
        for values in stack:
            ax.plot(steps, values, color=line["color"], lw=0.6, alpha=0.35, zorder=1)
        band_steps, low, high = bands[setting]
        if len(stack) > 1:
            ax.fill_between(band_steps, low, high, color=line["color"], alpha=0.25, lw=0,
                            zorder=2)
        if adaptive and setting != adaptive:
            ax.plot(curves[adaptive][0], curves[adaptive][2], color=color(adaptive), lw=1.3,
                    alpha=0.4, zorder=2.2)
        level_lines(ax)
        ax.plot(steps, mean, **dict(line, lw=min(line["lw"], 2.2)), ms=3)
        setting_axes(ax, task, setting, counts, end, (bottom, top))
    score_panel(side, settings, scores, bars, "eval score: each seed (○),\nmean and 95% t CI")
    level_lines(side)
    side.set_ylim(bottom, top)
    handles = [matplotlib.patches.Patch(color="0.92", label=f"the eval score's window: the "
                                        f"last {EVAL_LAST:.0%} of {STEP_UNITS[task]}")]
    if adaptive:
        handles.append(matplotlib.lines.Line2D([], [], color=color(adaptive), lw=1.3, alpha=0.4,
                                               label=f"{label(adaptive)}: its mean, faint in "
                                               "the other panels"))
    for name, level in levels.items():
        where = "" if name in within else (", above the axis" if level > top
                                           else ", below the axis")
        handles.append(matplotlib.lines.Line2D([], [], **REFERENCE_STYLES[controllers[name]],
                                               label=f"{name}: {level:.3g}{where}"))
    if took_off is not None:  # the take-off table's threshold
        where = "" if "took off" in within else ", off the axis"
        handles.append(matplotlib.lines.Line2D(
            [], [], **TOOK_OFF_STYLE,
            label=f"took off: {TOOK_OFF:.0%} of the best mean ({took_off:.3g}){where}"))
    # two columns of legend where the figure is wide enough for them (four panels across)
    legend_columns = 2 if fig.get_size_inches()[0] >= 9 else 1
    fig.legend(handles=handles, loc="outside lower center", ncol=min(legend_columns, len(handles)),
               fontsize=9, frameon=False)
    ylabel = {"tetris": "greedy lines per game",
              "arm_episodic": "success ratio (deterministic policy)",
              "arm_continuing": "paths per episode (deterministic policy)"}[task]
    if cap and task == "arm_continuing":
        ylabel = f"paths per episode, cut at {cap:,} steps (deterministic policy)"
    fig.supylabel(ylabel, fontsize=9.5)
    title = figure_title(TASKS[task][0], task, "greedy evaluations")
    hidden = [f"{count} run {where} it" for count, where in ((below, "below"), (above, "above"))
              if count]
    axis = "The y axis holds every evaluation of every seed."
    if hidden:
        axis = ("The y axis holds every seed's evaluations in the window (of the earlier ones, "
                f"{' and '.join(hidden)}).")
    caption = (f"{title}, a panel per setting on the same axes, no smoothing: each seed faint, "
               "the mean over seeds bold; band over the eval score's window: the 95% t "
               f"interval over seeds, {CLIP_NOTES[task]}. Last panel: each seed's eval "
               f"score, the mean and its 95% t CI over seeds (clipped likewise). {axis}")
    set_caption(fig, caption)
    name = TASKS[task][0].replace(".png", "_eval.png")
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


# the coin-flip figure's seed dots: those closer than this in γ1 (about a dot's width on its
# 0.5-1.0 axis) stack
DOT_GAP = 0.014


def stacked_levels(values, gap):
    """The level of each value's dot in a dot plot: from the lowest value up, the first level
    with no dot closer than `gap`."""
    levels = [0] * len(values)
    placed = {}
    for i in np.argsort(values, kind="stable"):
        level = 0
        while any(abs(values[i] - other) < gap for other in placed.get(level, [])):
            level += 1
        placed.setdefault(level, []).append(values[i])
        levels[i] = level
    return levels


def coin_flip_figure(groups, out):
    """Each task's meeting points (its grid, else its earlier runs) against the coin-flip null's,
    pooled over its seeds, with the paper's meeting γ1."""
    # one panel per task: its grid, else its earlier runs
    main = [next(g for g in groups if g[1] == task and "sweep" not in g[0])
            for task in PAPER_MEETING if any(g[1] == task for g in groups)]
    fig, axes = plt.subplots(1, len(main), figsize=(3.2 * len(main), 3.7), squeeze=False,
                             sharey=False)
    for ax, (title, task, rows) in zip(axes[0], main):
        rows = [r for r in rows if r["null"] is not None]
        if not rows:
            continue
        pooled = np.concatenate([r["null"] for r in rows])
        ax.hist(pooled, bins=np.linspace(0.5, 0.99, 50), density=True, color="0.75", zorder=0,
                label="null")
        # a dot per seed, stacked down from the top where dots would touch: lines at close
        # meeting points drew over each other and hid how many seeds met there
        met = [r["meeting"] for r in rows]
        levels = stacked_levels(met, DOT_GAP)
        ax.scatter(met, 0.93 - 0.075 * np.array(levels), s=22, color="tab:red", zorder=3,
                   transform=ax.get_xaxis_transform(),
                   label="meeting γ1: a dot per seed (close ones stacked)")
        ax.axvline(PAPER_MEETING[task], color="black", ls="--", label="the paper's meeting γ1")
        ax.set(title=f"{title}, {len(rows)} seeds", xlabel="γ1 where γ1 meets γ2", yticks=[])
    handles, labels = [], []
    for ax in axes[0]:  # the first panel that drew something: a skipped one has no legend entries
        if not labels:
            handles, labels = ax.get_legend_handles_labels()
    labels = [f"coin-flip null: Eq. 12 replayed {NULL_DRAWS:,} times per run with its own σ and "
              "c, fair-coin signs" if name == "null" else name for name in labels]
    fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8.5, frameon=False)
    fig.tight_layout(rect=(0, 0.16, 1, 1))
    fig.savefig(out / "fig_null_meeting.png", dpi=120)
    plt.close(fig)
    return out / "fig_null_meeting.png"


def spaced_ticks(ax, names, fontsize):
    """Label the rows of a strip plot with `names`, every row where their labels fit, else every
    second, third, ... row, the fewest skipped with no two labels overlapping. Call with the
    figure's size and panels set. Returns the step."""
    for step in range(1, len(names) + 1):
        rows = list(range(0, len(names), step))
        ax.set_yticks(rows, [names[row] for row in rows], fontsize=fontsize)
        ax.figure.canvas.draw()
        renderer = ax.figure.canvas.get_renderer()
        boxes = [label.get_window_extent(renderer) for label in ax.get_yticklabels()]
        if not any(a.overlaps(b) for a, b in zip(boxes, boxes[1:])):
            return step
    return len(names)


def move_order_figure(groups, out):
    """One panel per group (each task's grid, else its earlier runs, and the earlier Tetris
    critics): a strip per seed of Eq. 12's moves in the order they came, gamma2 down blue, gamma1
    up red, the seeds' rows numbered where the numbers fit (spaced_ticks). Sized to read at page
    width. None (and no stale figure left) if no group has moves."""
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
    fig, axes = plt.subplots(rows_n, cols, figsize=(3.5 * cols, 2.5 * rows_n + 1.0),
                             squeeze=False, layout="constrained")
    colours = matplotlib.colors.ListedColormap(["tab:blue", "tab:red"])
    seeds = []
    for ax, (title, _, rows) in zip(axes.flat, panels):
        rows = sorted(rows, key=lambda r: r["seed"])
        strips = np.full((len(rows), max(len(r["moves"]) for r in rows)), np.nan)
        for i, r in enumerate(rows):
            strips[i, :len(r["moves"])] = r["moves"]
        ax.imshow(strips, aspect="auto", cmap=colours, vmin=0, vmax=1,
                  interpolation="nearest")
        ax.set_title(title, fontsize=10)
        ax.set_xlabel("moves of Eq. 12, in order", fontsize=9.5)
        ax.set_ylabel("seed", fontsize=9.5)
        ax.tick_params(labelsize=9)
        seeds.append((ax, [str(r["seed"]) for r in rows]))
    for ax in list(axes.flat)[len(panels):]:
        ax.set_visible(False)
    handles = [matplotlib.patches.Patch(color="tab:blue",
                                        label="γ2 moved down: mean A(γ1) > mean A(γ2)"),
               matplotlib.patches.Patch(color="tab:red",
                                        label="γ1 moved up: mean A(γ1) < mean A(γ2)")]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=9.5,
               frameon=False)
    fig.suptitle("Eq. 12's moves in the order they came, one strip per seed (no smoothing)",
                 fontsize=11)
    for ax, names in seeds:
        spaced_ticks(ax, names, fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


# the y label of each task's eval score (a run's mean over its last 20% of evaluations)
EVAL_LABELS = {"tetris": "eval score: greedy lines per game", "arm_episodic":
               "eval score: greedy success ratio", "arm_continuing": "eval score: greedy paths"}


# where a seed's label may go beside its dot, in points, tried in this order
LABEL_OFFSETS = [(4, 3, "left", "bottom"), (4, -3, "left", "top"), (-4, 3, "right", "bottom"),
                 (-4, -3, "right", "top")]


def place_labels(ax, points, texts, fontsize, obstacles=(), radius=4.0):
    """Label each of `points` (data coordinates) with its text where the label fits: the points
    farthest from their median first, each at the first of LABEL_OFFSETS where its box overlaps
    no label placed before, no other point, no obstacle ((x0, y0, x1, y1) in data coordinates:
    an error bar) and stays inside the axes, points and obstacles padded by `radius` pixels, and
    its centre is nearer its point than any other (a reader pairs a label with the nearest dot);
    a label that fits nowhere is left out. Call once the layout is final. Returns the texts
    drawn."""
    renderer = ax.figure.canvas.get_renderer()
    frame = ax.get_window_extent(renderer)
    pixels = ax.transData.transform(np.asarray(points, float))
    corners = ax.transData.transform(np.reshape(np.asarray(obstacles, float), (-1, 2)))
    dots = [matplotlib.transforms.Bbox.from_bounds(x - radius, y - radius, 2 * radius,
                                                   2 * radius) for x, y in pixels]
    dots += [matplotlib.transforms.Bbox([[min(a[0], b[0]) - radius, min(a[1], b[1]) - radius],
                                         [max(a[0], b[0]) + radius, max(a[1], b[1]) + radius]])
             for a, b in zip(corners[::2], corners[1::2])]
    spread = np.hypot(*(pixels - np.median(pixels, axis=0)).T)
    placed = []
    drawn = []
    for i in np.argsort(-spread, kind="stable"):
        others = [dot for j, dot in enumerate(dots) if j != i]
        for dx, dy, ha, va in LABEL_OFFSETS:
            note = ax.annotate(texts[i], points[i], xytext=(dx, dy), textcoords="offset points",
                               ha=ha, va=va, fontsize=fontsize, color=color("adaptive"))
            box = note.get_window_extent(renderer)
            inside = (frame.x0 <= box.x0 and box.x1 <= frame.x1 and frame.y0 <= box.y0
                      and box.y1 <= frame.y1)
            distances = np.hypot(*(pixels - [(box.x0 + box.x1) / 2, (box.y0 + box.y1) / 2]).T)
            nearest = distances.argmin() == i
            if inside and nearest and not any(box.overlaps(other) for other in placed + others):
                placed.append(box)
                drawn.append(texts[i])
                break
            note.remove()
    return drawn


def meeting_figure(results, out):
    """One panel per task: each finished adaptive seed's eval score against its final γ1 (where γ1
    met γ2), labelled where the label fits (place_labels), the least-squares line through them,
    and each fixed γ's mean eval score and t CI over seeds (clipped to what the measure can take)
    drawn at its γ. Sized to read at page width. results: {task: ({setting: {seed: score}},
    {setting: {seed: γ1}})}. None if no task has 2 adaptive seeds."""
    path = out / "fig_meeting_score.png"
    tasks = [task for task, found in results.items()
             if found and len(found[0].get("adaptive", {})) >= 2]
    if not tasks:
        path.unlink(missing_ok=True)
        return None
    fig, axes = plt.subplots(1, len(tasks), figsize=(max(5.5, 3.5 * len(tasks)), 4.6),
                             squeeze=False, layout="constrained", dpi=120)
    labels = []
    for ax, task in zip(axes[0], tasks):
        scores, finals = results[task]
        seeds = sorted(scores["adaptive"])
        met = np.array([finals["adaptive"][seed] for seed in seeds])
        score = np.array([scores["adaptive"][seed] for seed in seeds])
        fixed = []
        for setting in sorted((k for k in scores if k.startswith("fixed")), key=setting_order):
            values = list(scores[setting].values())
            low, high = score_interval(task, values)
            mean = np.mean(values)
            fixed.append((float(setting[5:]), low, float(setting[5:]), high))
            # hollow and on top: a seed's dot under it shows through
            ax.errorbar(float(setting[5:]), mean, yerr=[[mean - low], [high - mean]],
                        color=color(setting), marker="s", ms=7, mfc="none", mew=1.6,
                        capsize=3, lw=1.4, zorder=6)
        ax.scatter(met, score, color=color("adaptive"), zorder=5, s=30)
        labels.append((ax, np.column_stack([met, score]), [f"s{seed}" for seed in seeds],
                       fixed))
        slope, intercept, t_ci, _, r = slope_interval(met, score)
        fit = ""
        if not np.isnan(slope):  # the seeds met at more than one γ1
            xs = np.linspace(met.min(), met.max(), 2)
            ax.plot(xs, slope * xs + intercept, color=color("adaptive"), lw=1.2, ls="--")
            fit = f"\nslope {slope / 100:+.3g} per +0.01 of γ1"
            if t_ci is not None:
                fit += f"\n95% t CI [{t_ci[0] / 100:+.3g}, {t_ci[1] / 100:+.3g}], r = {r:.2f}"
        ax.axvline(PAPER_MEETING[task], color="black", ls=":", lw=1.2)
        name = TASKS[task][3].split(" (")[1].rstrip(")")
        ax.set_title(f"{name}: {len(seeds)} adaptive seeds{fit}", fontsize=10)
        ax.set_xlabel("final γ1 (adaptive); γ (fixed)", fontsize=10.5)
        ax.set_ylabel(EVAL_LABELS[task], fontsize=10.5)
        ax.tick_params(labelsize=9.5)
    handles = [
        matplotlib.lines.Line2D([], [], color=color("adaptive"), marker="o", ls="none", ms=6,
                                label="adaptive: each seed at its final γ1 (where γ1 met γ2), "
                                "labelled where it fits"),
        matplotlib.lines.Line2D([], [], color="0.35", marker="s", ms=7, mfc="none", mew=1.6,
                                lw=1.4,
                                label="fixed γ at its γ: mean, 95% t CI over seeds (clipped at "
                                "0, a ratio at 1)"),
        matplotlib.lines.Line2D([], [], color=color("adaptive"), ls="--", lw=1.2,
                                label="least-squares line over adaptive's seeds (slope above "
                                "each panel)"),
        matplotlib.lines.Line2D([], [], color="black", ls=":", lw=1.2,
                                label="the paper's meeting γ1")]
    fig.legend(handles=handles, loc="outside lower center", ncol=2 if len(tasks) > 1 else 1,
               fontsize=9.5, frameon=False)
    title = ("Does where γ1 meets decide how adaptive does? Eval score against the meeting γ1 "
             "(every seed's values: tables.md)")
    # 11 pt text: one panel's figure takes the title on two lines
    fig.suptitle(fill_to_width(fig, title, chars_per_inch=12), fontsize=11)
    # the labels' room depends on where the panels end up: fix the layout, then place them
    fig.canvas.draw()
    fig.set_layout_engine("none")
    for ax, points, texts, fixed in labels:
        place_labels(ax, points, texts, fontsize=8.5, obstacles=fixed, radius=5.0)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
