"""Which delta for SAC's sigma (Eq. 13)? A sac_adg.py run that also logs the alternatives.

    python figures/sac_delta_probe.py --run-dir runs/sac_delta/episodic -- --gamma adaptive --seed 1
    python figures/sac_delta_probe.py --run-dir runs/sac_delta/continuing -- --gamma adaptive \\
        --seed 1 --env-id PlanarArmContinuing-v0

It runs sac_adg.py unchanged (the same logs, to the bit) and, at every adaptation step, also writes
to RUN_DIR/deltas.csv three measures of critic 1's squared one-step TD error:

- v_interval: what sac_adg.py uses, (r + gamma1 V_psi1(s') - V_psi1(s))^2 averaged over the
  interval's --adapt-every batches (the paper's delta, over the paper's "epoch");
- v_single: the same on the adaptation step's one batch of 128;
- q_single: the batch mean of Q_theta1's squared TD error against r + gamma1 V'(s'), the delta
  sac_adg.py used before (issue 11).

`make_figures.py` turns the deltas into the sigma each would give (Eq. 13) and tabulates their
spread. The extra lines are inserted into a copy of sac_adg.py's source at the adaptation step,
which then runs as a script; nothing is imported from here by the agent.
"""
import argparse
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ANCHOR = '        sigma = correction(state.delta_prev, delta)  # Eq. 13\n'
PROBE = ANCHOR + '''\
        with torch.no_grad():
            q_target_1 = soft_q_target(reward, terminated, v_next[0], gammas[0])
            q_delta = (q_target_1 - q[0]).pow(2).mean().item()
            v_single = (td_target - v[0]).pow(2).mean().item()
        PROBE.write(f"{state.global_step},{delta},{v_single},{q_delta}\\n")
        PROBE.flush()
'''
OPEN = "    run = open_run(args)\n"
OPEN_PROBE = OPEN + '''\
    global PROBE
    import os
    PROBE = open(os.path.join(os.environ["PROBE_DIR"], "deltas.csv"), "w")
    PROBE.write("step,v_interval,v_single,q_single\\n")
'''


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--run-dir", required=True,
                        help="the run folder; deltas.csv goes there too")
    parser.add_argument("agent_args", nargs=argparse.REMAINDER,
                        help="sac_adg.py's arguments, after --")
    args = parser.parse_args()
    source = (ROOT / "sac_adg.py").read_text()
    if source.count(ANCHOR) != 1 or source.count(OPEN) != 1:
        sys.exit("sac_delta_probe.py: sac_adg.py has changed; update the probe's anchors")
    source = source.replace(ANCHOR, PROBE).replace(OPEN, OPEN_PROBE)
    os.makedirs(args.run_dir, exist_ok=True)
    os.environ["PROBE_DIR"] = args.run_dir
    agent_args = [a for a in args.agent_args if a != "--"]
    sys.argv = ["sac_adg.py", *agent_args, "--run-dir", args.run_dir]
    sys.path.insert(0, str(ROOT))
    exec(compile(source, str(ROOT / "sac_adg.py"), "exec"), {"__name__": "__main__"})


if __name__ == "__main__":
    main()
