"""Statistics of the runs: confidence intervals over seeds (bootstrap, Student t, Welch), t
quantiles, a run's eval score and its rise, the curves' smoothing and binning, and the null model of
the meeting point (Eq. 12 replayed with fair-coin signs: the coin-flip test and the order of the
moves).
"""

import contextlib
import math

import numpy as np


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


def weighted_tail_mean(values, weights, fraction):
    """Mean over the last `fraction` of the episodes (a compact run: of its games, in whole
    blocks)."""
    after = np.cumsum(weights[::-1])[::-1] - weights  # episodes after each row's
    tail = after < fraction * weights.sum()
    return float(np.average(values[tail], weights=weights[tail]))


# the "average" rows of Tables 2 and 4 (and the training figures' last panel): each run's last
# 10% of episodes
LAST_FRACTION = 0.1


def training_score(task, episodes):
    """A run's score in its training table: the episodic arm's success ratio over its last 100
    episodes, else its mean lines or paths over its last LAST_FRACTION of episodes."""
    if task == "arm_episodic":
        return float(episodes["goal_reached"][-100:].mean())
    key = "lines" if task == "tetris" else "paths"
    return weighted_tail_mean(episodes[key], episodes["weight"], LAST_FRACTION)


def binned_by_step(steps, values, edges, weights=None):
    """Mean of the episodes that ended in each bin [edges[i], edges[i + 1]) of env steps (weighted:
    a compact run's blocks count their games); a bin with none carries the bin before it (NaN
    before the first episode)."""
    weights = np.ones(len(values)) if weights is None else weights
    which = np.searchsorted(edges, steps, side="right") - 1
    means = np.full(len(edges) - 1, np.nan)
    for b in range(len(edges) - 1):
        inside = which == b
        means[b] = (np.average(values[inside], weights=weights[inside]) if inside.any()
                    else (means[b - 1] if b else np.nan))
    return means


EVAL_LAST = 0.2  # a run's eval score: the mean of its evaluations in the last 20% of its env steps


def eval_score(steps, means):
    """A run's eval score: the mean of its evaluations after 80% of its last one's step, the end of
    a finished run (every evaluation plays the same number of episodes, so it is the mean over
    those episodes too)."""
    return float(means[steps > (1 - EVAL_LAST) * steps[-1]].mean())


def eval_score_before(steps, means):
    """The eval score had the run stopped at 80% of its last evaluation's step: the mean of its
    evaluations in (0.64 end, 0.8 end]; None if there are none."""
    end = (1 - EVAL_LAST) * steps[-1]
    inside = (steps > (1 - EVAL_LAST) * end) & (steps <= end)
    return float(means[inside].mean()) if inside.any() else None


def last_rise(by_seed):
    """The seeds' mean eval score's rise over the runs' last 20% of steps, (S(B) - S(0.8 B)) / S(B):
    the pilot's flatness measure applied to the grid's own runs. None if a run has no evaluation
    before the window or the mean score is not positive."""
    runs = [by_seed[seed] for seed in sorted(by_seed)]
    before = [eval_score_before(*run) for run in runs]
    now = np.mean([eval_score(*run) for run in runs])
    if any(b is None for b in before) or now <= 0:
        return None
    return (now - np.mean(before)) / now


def eval_scores(evals):
    """{setting: [eval score of each seed, in seed order]}."""
    return {setting: [eval_score(*by_seed[seed]) for seed in sorted(by_seed)]
            for setting, by_seed in evals.items()}


def eval_scores_by_seed(evals):
    """{setting: {seed: eval score}}: eval_scores with the seeds kept, for paired comparisons."""
    return {setting: {seed: eval_score(*by_seed[seed]) for seed in sorted(by_seed)}
            for setting, by_seed in evals.items()}


def best_mean(scores):
    """The highest mean eval score over the settings ({setting: per seed}), 0 if there are none."""
    return max((np.mean(v) for v in scores.values() if len(v)), default=0.0)


# a run has started to learn once it scores 5% of the best: the eval tables and pilot.py
STARTED = 0.05
# a run has taken off at its first evaluation scoring a quarter of the best setting's mean
TOOK_OFF = 0.25


def take_off_step(steps, means, threshold):
    """The env step of a run's first evaluation scoring at least `threshold`, or None."""
    reached = steps[means >= threshold]
    return float(reached[0]) if len(reached) else None


def t_quantile(p, df):
    """Student t quantile (df > 0, 0.5 < p < 1): the t CDF integrated from its density, inverted
    by bisection."""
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
    """Student t CI of the mean over the first axis (the seeds): mean ± t_{n-1} sd / sqrt(n).
    `values` (S,) or (S, L); returns (low, high) of shape () or (L,). With 5 seeds the percentile
    bootstrap covers only about 85% where it says 95%; this is the interval the eval tables use."""
    values = np.asarray(values, float)
    mean = values.mean(axis=0)
    half = (t_quantile(0.5 + level / 2, len(values) - 1) * values.std(axis=0, ddof=1)
            / math.sqrt(len(values)))
    return mean - half, mean + half


def welch_interval(a, b, level=0.95):
    """Welch's t CI of mean(a) - mean(b) (unequal variances; Welch-Satterthwaite degrees of
    freedom)."""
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


# The rule that picks an interval for a claim, written once: seeds are shared across settings
# (seed s gives every setting the same warm-up and evaluation episodes), so two settings' seed
# scores may move together. Where they do, the per-seed differences are the sharper comparison.
PAIRING_RULE = ("paired where the two settings' seed scores correlate: the 95% interval of their "
                "Pearson r over shared seeds (Fisher z) lies above 0, which takes at least 4 "
                "shared seeds; unpaired (Welch, and the bootstrap of each setting's seeds) "
                "otherwise")
NORMAL_975 = 1.959963984540054  # the 97.5% quantile of the standard normal


def correlation_interval(a, b, level=0.95):
    """Pearson r of paired values a, b and its Fisher z interval, tanh(atanh r -+ z / sqrt(n - 3));
    (r, (low, high)), the interval (-1, 1) below 4 pairs, r nan where either side is constant."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.std() == 0 or b.std() == 0:
        return math.nan, (-1.0, 1.0)
    r = float(np.corrcoef(a, b)[0, 1])
    if len(a) < 4:
        return r, (-1.0, 1.0)
    if abs(r) >= 1:
        return r, (r, r)
    assert level == 0.95, "NORMAL_975 is the 95% quantile"
    half = NORMAL_975 / math.sqrt(len(a) - 3)
    return r, (math.tanh(math.atanh(r) - half), math.tanh(math.atanh(r) + half))


def paired_bootstrap_ci(differences, n_boot=10_000, level=0.95, seed=0):
    """Percentile bootstrap CI of the mean per-seed difference: seeds resampled with replacement,
    each keeping both of its settings' scores."""
    differences = np.asarray(differences, float)
    rng = np.random.default_rng(seed)
    means = differences[rng.integers(0, len(differences), (n_boot, len(differences)))].mean(axis=1)
    return tuple(np.percentile(means, [50 * (1 - level), 50 * (1 + level)]))


def interval_sign(*intervals):
    """+1 or -1 where every interval excludes 0 on that side, else 0."""
    if min(low for low, _ in intervals) > 0:
        return 1
    if max(high for _, high in intervals) < 0:
        return -1
    return 0


def compare(a, b):
    """Setting a against setting b, each {seed: eval score}: both readings and the one PAIRING_RULE
    picks. Returns a dict: diff (mean a - mean b), welch and boot (the unpaired CIs), shared (the
    seeds both ran), paired_diff with paired_t and paired_boot (the mean per-seed difference and its
    t and bootstrap CIs; None below 2 shared seeds), r and r_interval (over the shared seeds),
    uses ('paired' or 'unpaired'), sign (+1 or -1 where both CIs of the reading used exclude 0,
    else 0) and other_sign (the same of the reading not used; None without a paired reading).
    Per-seed differences that are all equal give a paired CI of zero width (resolved unless 0)."""
    values_a, values_b = list(a.values()), list(b.values())
    welch, boot = welch_interval(values_a, values_b), difference_ci(values_a, values_b)
    shared = sorted(set(a) & set(b))
    result = dict(diff=float(np.mean(values_a) - np.mean(values_b)), welch=welch, boot=boot,
                  shared=shared, paired_diff=None, paired_t=None, paired_boot=None,
                  r=math.nan, r_interval=(-1.0, 1.0), uses="unpaired")
    if len(shared) >= 2:
        differences = np.array([a[seed] - b[seed] for seed in shared])
        result["paired_diff"] = float(differences.mean())
        if differences.std() == 0:
            result["paired_t"] = (result["paired_diff"], result["paired_diff"])
        else:
            result["paired_t"] = t_interval(differences)
        result["paired_boot"] = paired_bootstrap_ci(differences)
        r, r_interval = correlation_interval([a[s] for s in shared], [b[s] for s in shared])
        result["r"] = r
        result["r_interval"] = r_interval
        if r_interval[0] > 0:
            result["uses"] = "paired"
    unpaired_sign = interval_sign(welch, boot)
    paired_sign = None
    if result["paired_t"] is not None:
        paired_sign = interval_sign(result["paired_t"], result["paired_boot"])
    if result["uses"] == "paired":
        result["sign"] = paired_sign
        result["other_sign"] = unpaired_sign
    else:
        result["sign"] = unpaired_sign
        result["other_sign"] = paired_sign
    return result


SEEDS_LIMIT = 1000  # seeds_to_resolve's answer above this: "more than 1,000"


def seeds_to_resolve(comparison, a, b, margin=None):
    """The fewest seeds per setting at which the t interval of the reading a comparison uses
    (stats.compare: the paired t of the per-seed differences, or Welch's) would have a half-width
    below `margin`, if the seeds' spread stayed as measured: by default the measured difference,
    so the interval would just exclude 0. a, b: the two settings' {seed: score}. inf where the
    margin is not positive or it would take more than SEEDS_LIMIT. The bootstrap CI is not
    projected; at these seed counts it is about as wide as the t interval or narrower."""
    if comparison["uses"] == "paired":
        difference = comparison["paired_diff"]
        shared = comparison["shared"]
        spread = np.std([a[seed] - b[seed] for seed in shared], ddof=1)
    else:
        difference = comparison["diff"]
        variance_a = np.var(list(a.values()), ddof=1)
        variance_b = np.var(list(b.values()), ddof=1)
    if margin is None:
        margin = abs(difference)
    if not margin > 0:
        return math.inf

    def half_width(n):
        """The t interval's half-width with n seeds (on each side, unpaired)."""
        if comparison["uses"] == "paired":
            return t_quantile(0.975, n - 1) * spread / math.sqrt(n)
        standard_error = math.sqrt((variance_a + variance_b) / n)
        if standard_error == 0:
            return 0.0
        # Welch-Satterthwaite degrees of freedom with n seeds on each side
        degrees = (variance_a + variance_b) ** 2 * (n - 1) / (variance_a ** 2 + variance_b ** 2)
        return t_quantile(0.975, degrees) * standard_error

    if half_width(SEEDS_LIMIT) >= margin:
        return math.inf
    # the half-width falls as n grows: bisect for the first n below the margin
    low, high = 1, SEEDS_LIMIT  # half_width(low) is not below it (n = 1 has no interval)
    while high - low > 1:
        middle = (low + high) // 2
        if half_width(middle) < margin:
            high = middle
        else:
            low = middle
    return high


def used_intervals(comparison):
    """The two CIs (t or Welch, and bootstrap) of the reading a comparison's verdict uses."""
    if comparison["uses"] == "paired":
        return comparison["paired_t"], comparison["paired_boot"]
    return comparison["welch"], comparison["boot"]


def slope_interval(x, y, n_boot=10_000, level=0.95, seed=0):
    """Least-squares slope of y on x over seeds, with its t CI (n - 2 degrees of freedom) and a
    percentile bootstrap CI (seeds resampled with their (x, y) pair; resamples with one distinct
    x skipped). Returns (slope, intercept, t CI, bootstrap CI, Pearson r); the CIs are None below
    3 seeds, and all five are nan (the CIs None) where every x is the same."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if np.ptp(x) == 0:  # every seed at one x: no slope
        return math.nan, math.nan, None, None, math.nan
    slope, intercept = np.polyfit(x, y, 1)
    r = float(np.corrcoef(x, y)[0, 1]) if x.std() > 0 and y.std() > 0 else math.nan
    if len(x) < 3:
        return float(slope), float(intercept), None, None, r
    residuals = y - (slope * x + intercept)
    standard_error = math.sqrt(residuals @ residuals / (len(x) - 2) / ((x - x.mean()) ** 2).sum())
    half = t_quantile(0.5 + level / 2, len(x) - 2) * standard_error
    pick = np.random.default_rng(seed).integers(0, len(x), (n_boot, len(x)))
    xs = x[pick] - x[pick].mean(axis=1, keepdims=True)
    ys = y[pick] - y[pick].mean(axis=1, keepdims=True)
    spread = (xs ** 2).sum(axis=1)
    kept = spread > 1e-12 * max(1.0, float((x ** 2).sum()))
    slopes = (xs * ys).sum(axis=1)[kept] / spread[kept]
    boot = tuple(np.percentile(slopes, [50 * (1 - level), 50 * (1 + level)]))
    return float(slope), float(intercept), (slope - half, slope + half), boot, r


def seeds_for_precision(values, target=0.2):
    """The fewest seeds whose t CI half-width, t_{n-1} sd / sqrt(n), is at most `target` of the
    mean, with these seeds' mean and spread; inf if the mean is not positive."""
    values = np.asarray(values, float)
    mean, sd = values.mean(), values.std(ddof=1)
    if not np.isfinite(mean) or not np.isfinite(sd) or mean <= 0:
        return math.inf
    n = max(2, len(values))
    while t_quantile(0.975, n - 1) * sd / math.sqrt(n) > target * mean and n < 10_000:
        n += 1
    return n


NULL_DRAWS = 10_000  # fair-coin replays of Eq. 12 per run


def null_meeting_points(sigmas, c, gamma1_init=0.5, gamma2_init=0.99, draws=NULL_DRAWS, seed=0):
    """Where Eq. 12 makes gamma1 and gamma2 meet if the sign of mean A(gamma1) - mean A(gamma2) were
    a fair coin, `draws` times, with a run's own step sizes c / sigma_t (its logged sigmas, in
    order).

    Either branch of Eq. 12 closes the gap gamma2 - gamma1 by c / sigma_t, so when they meet is
    fixed by the sigmas alone; where is gamma1_init plus the steps that went to gamma1 (heads),
    the last step only as far as the gap left. With sigma = 1 and c = 0.01 from (0.5, 0.99): 49
    steps, the meeting point 0.5 + 0.01 x Binomial(49, 1/2), mean 0.745, sd 0.035."""
    steps = c / np.asarray(sigmas, float)
    gap = gamma2_init - gamma1_init
    closed = np.cumsum(steps)
    k = int(np.searchsorted(closed, gap * (1 - 1e-12))) + 1  # steps until the gap closes
    if k > len(steps):
        raise ValueError(f"the {len(steps)} logged sigmas end before the gap of {gap:g} closes")
    moves = steps[:k].copy()
    # the last step stops at the other discount
    moves[-1] = gap - (closed[k - 2] if k > 1 else 0.0)
    heads = np.random.default_rng(seed).random((draws, k)) < 0.5
    return gamma1_init + heads @ moves


def binomial_p_two_sided(k, n):
    """Two-sided p-value of k heads in n fair-coin flips (exact; the distribution is symmetric)."""
    tail = sum(math.comb(n, i) for i in range(min(k, n - k) + 1)) / 2 ** n
    return min(1.0, 2 * tail)


# the mean meeting point of Eq. 12 with fair-coin signs from (0.5, 0.99)
COIN_MEETING = (0.5 + 0.99) / 2


def coin_flip_test(run):
    """One run's row: two-critic updates, the share with mean A(gamma1) < mean A(gamma2) and its
    two-sided binomial p-value, the meeting gamma1, the env step it met at (and its share of the
    run's budget) and its percentile among the null's meeting points."""
    up = run["updates"]
    two = ~np.isnan(up["adv2_mean"])
    lower = int((up["adv1_mean"][two] < up["adv2_mean"][two]).sum())
    met = np.flatnonzero(up["gamma1"] == up["gamma2"])
    row = dict(seed=run["seed"], c=run["c"], n=int(two.sum()), share=lower / max(1, two.sum()),
               p=binomial_p_two_sided(lower, int(two.sum())), meeting=float("nan"), null=None,
               percentile=float("nan"), met_step=None, met_share=None)
    if len(met):  # a run that never met (or was cut short) has no meeting point to place
        row["meeting"] = meeting = float(up["gamma1"][met[0]])
        row["met_step"] = int(up["global_step"][met[0]])
        if run.get("total_steps"):
            row["met_share"] = row["met_step"] / run["total_steps"]
        # sigmas that cannot close the gap: not Eq. 12's own log
        with contextlib.suppress(ValueError):
            row["null"] = null = null_meeting_points(up["sigma"], run["c"], run["gamma1_init"],
                                                     run["gamma2_init"])
            row["percentile"] = 100 * float((null < meeting).mean()
                                            + 0.5 * (null == meeting).mean())
    return row


def coin_flip_groups(groups):
    """(title, task, coin_flip_test rows) for each of adaptive_groups."""
    return [(title, task, [coin_flip_test(r) for r in runs]) for title, task, runs in groups]


def move_order(run, draws=NULL_DRAWS, seed=0):
    """When each discount moved, in one adaptive run, over its two-critic updates where Eq. 12
    moved one:
    - `lead`: how many moves in a row, from the first, moved gamma2 down; `gamma2_lead`: gamma2
      after them; `lead_p`: the chance of a lead that long if the signs were exchangeable (the
      coin-flip null, given the run's counts): C(n2, lead) / C(n, lead);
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
    lead = int(np.argmax(gamma1_up))  # the first gamma1 move's position: the gamma2 moves before it
    pairs = n1 * (n - n1)
    # pairs (gamma2 move, later gamma1 move)
    order = (np.flatnonzero(gamma1_up).sum() - n1 * (n1 - 1) / 2) / pairs
    # n1 random positions among n
    placed = np.random.default_rng(seed).random((draws, n)).argsort(1)[:, :n1]
    null = (placed.sum(1) - n1 * (n1 - 1) / 2) / pairs
    extreme = min((null >= order - 1e-12).sum(), (null <= order + 1e-12).sum())
    row.update(lead=lead, gamma2_lead=float(gamma2[lead - 1]) if lead else run["gamma2_init"],
               lead_p=math.comb(n - n1, lead) / math.comb(n, lead), order=float(order),
               p=min(1.0, 2 * (1 + extreme) / (draws + 1)),
               gamma2_moves=(float(a1[~gamma1_up].mean()), float(a2[~gamma1_up].mean())),
               gamma1_moves=(float(a1[gamma1_up].mean()), float(a2[gamma1_up].mean())))
    return row


def move_order_groups(groups):
    """(title, task, move_order rows) for those of adaptive_groups whose runs log advantage
    means."""
    found = []
    for title, task, runs in groups:
        rows = [r for r in map(move_order, runs) if r is not None]
        found += [(title, task, rows)] if rows else []
    return found
