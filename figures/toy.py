"""The toy examples of the paper's section 3.2 (Figures 2 and 3), from exact formulas.

Figure 2: a continuing task where the optimal policy depends on γ (a reward of 1 every 2 steps
against 2 every 3 steps). Figure 3: the return of a loop with an uncertain reward, and the spread
of the TD errors that reach its start.
"""

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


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
    """Figures 2 and 3 into `out`; returns their paths (fig02_toy_continuing.png,
    fig03_toy_uncertain.png)."""
    g = np.linspace(0.3, 0.99, 300)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.plot(g, q_every_k(g, 1, 2), label=r"$\pi_1$: 1 every 2 steps")
    ax.plot(g, q_every_k(g, 2, 3), label=r"$\pi_2$: 2 every 3 steps")
    gx = crossover_gamma()
    ax.axvline(gx, color="grey", ls=":", label=f"crossover γ = {gx:.4f}")
    ax.set(xlabel="γ", ylabel="Q", yscale="log",
           title="Figure 2: the optimal policy depends on γ")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "fig02_toy_continuing.png", dpi=120)
    plt.close(fig)

    g = np.linspace(0.3, 0.95, 300)
    mean1, var1 = uncertain_loop(g)
    fig, (a, b) = plt.subplots(1, 2, figsize=(9, 3.5))
    a.plot(g, mean1, label=r"$\pi_1$: r ∈ {−1, 4} every 5 steps, mean")
    a.fill_between(g, mean1 - np.sqrt(var1), mean1 + np.sqrt(var1), alpha=0.25,
                   label=r"$\pi_1$: ± 1 sd of $G_1$")
    a.plot(g, q_every_k(g, 2, 3), label=r"$\pi_2$: 2 every 3 steps (deterministic)")
    a.set(xlabel="γ", ylabel="return from the loop's start",
          title="Figure 3: return and its spread")
    a.legend(fontsize=7)
    b.plot(g, var1,
           label=r"Var$(G_1 - V(s_1))$ = $\sum_k \gamma^{2k}$ Var $\delta_{1+k}$")
    b.axhline(np.var([-1.0, 4.0]), color="grey", ls=":",
              label="Var of the one TD error at the reward step")
    b.set(xlabel="γ", ylabel="variance", yscale="log",
          title=r"TD errors reaching $s_1$ ($\pi_1$, exact V)")
    b.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "fig03_toy_uncertain.png", dpi=120)
    plt.close(fig)
    return [out / "fig02_toy_continuing.png", out / "fig03_toy_uncertain.png"]
