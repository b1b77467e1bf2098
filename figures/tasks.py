"""The three tasks of the paper's grids and their discount settings: each task's figures and table,
the paper's numbers, and how a setting ('adaptive', 'increasing', 'fixed<gamma>') is named and
ordered in every figure and table."""

# The paper's numbers, to print beside ours (Tables 2-4; keys are our settings).
PAPER = {
    "tetris": {"adaptive": (318, 139.28, 0.7214), "increasing": (37, 29.94, 0.99),
               "fixed0.99": (49, 25.98, 0.99), "fixed0.9": (115, 65.03, 0.9),
               "fixed0.7": (179, 97.94, 0.7), "fixed0.5": (61, 35.87, 0.5)},
    "arm_episodic": {"adaptive": (0.8846, 0.98), "increasing": (0.8915, 0.98),
                     "fixed0.98": (0.8884, 0.98), "fixed0.8": (0.8222, 0.8),
                     "fixed0.7": (0.7833, 0.7), "fixed0.5": (0.6588, 0.5)},
    "arm_continuing": {"adaptive": (464, 287.77, 0.7591), "increasing": (409, 194.74, 0.99),
                       "fixed0.99": (256, 155.76, 0.99), "fixed0.9": (351, 212.87, 0.90),
                       "fixed0.75": (421, 231.86, 0.75), "fixed0.5": (388, 189.09, 0.5)},
}
TASKS = {  # task: (figure of the measure, y label, figure of gamma, paper's table)
    "tetris": ("fig08_tetris_lines.png", "lines per game", "fig09_tetris_gamma.png",
               "Table 2 (Tetris)"),
    "arm_episodic": ("fig12_arm_success.png", "success ratio (last 100 episodes)",
                     "fig13_arm_gamma.png", "Table 3 (episodic arm)"),
    "arm_continuing": ("fig14_continuing_paths.png", "paths per episode",
                       "fig15_continuing_gamma.png", "Table 4 (continuing arm)"),
}
# what one env step is in each task, for the figures' step axes: a Tetris step places a piece
STEP_UNITS = {"tetris": "placements", "arm_episodic": "env steps", "arm_continuing": "env steps"}
PAPER_MEETING = {"tetris": 0.7214, "arm_episodic": 0.98, "arm_continuing": 0.7591}  # its final γ1


def setting_order(setting):
    """Sort key: adaptive first (Eq. 17 critics before T-step ones), then increasing, then the fixed
    γ from the highest."""
    order = {"adaptive_td": (0, 0), "adaptive": (0, 1), "adaptive_mc": (0, 1), "increasing": (1, 0)}
    return order.get(setting) or (2, -float(setting[5:]))


def label(setting):
    """A setting's name in legends and rows: 'adaptive', 'increasing', 'γ = 0.9', ..."""
    if setting in ("adaptive_td", "adaptive_mc"):
        return ("adaptive, Eq. 17 critics" if setting == "adaptive_td"
                else "adaptive, T-step critics")
    return setting if not setting.startswith("fixed") else f"γ = {setting[5:]}"


def seed_count(n):
    """'1 seed', '5 seeds'."""
    return f"{n} seed{'s' if n > 1 else ''}"
