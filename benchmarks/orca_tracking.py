"""What unicycle tracking costs ORCAPolicy: variants under the bench's start variation.

Run from the repository root: ``python benchmarks/orca_tracking.py`` (prints a Markdown table).
Contacts by the independent oracle (tests/controllers/coordination/oracle.py).
"""

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the oracle lives in tests/
import zonoenv
from controllers.base import run_episode
from controllers.baselines.orca import ORCAPolicy
from tests.controllers.coordination.oracle import find_contacts

VARIANTS = {
    "default (margin 0.15, lines kept, least)": {},
    "respect_lines=False (plain heading controller)": {"respect_lines": False},
    "margin=0.1": {"margin": 0.1},
    "margin=0": {"margin": 0.0},
    "infeasible=stop": {"infeasible": "stop"},
}
SEEDS = range(8)
print(
    "| variant | scenario | robots arrived | episodes with a robot-robot contact | contacts"
    " | min centre distance [m] |"
)
print("|---|---|---|---|---|---|")
t0 = time.time()
for label, kw in VARIANTS.items():
    for scen in ("crossing", "circle_swap:n=8"):
        env = zonoenv.parallel_env(scen, start_noise=0.02, start_time_jitter=0.5)
        arrived = n = bad = contacts = 0
        sep = np.inf
        for seed in SEEDS:
            rec = run_episode(env, ORCAPolicy(**kw), seed=seed)
            rep = find_contacts(env.scenario, rec["poses"], rec["actions"], env.start_times)
            rr = [c for c in rep.contacts if c.kind == "robot-robot"]
            bad += bool(rr)
            contacts += len(rr)
            arrived += sum(bool(f["reached"]) for f in rec["final"].values())
            n += env.scenario.n_robots
            p = rec["poses"][:, :, :2]
            d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)
            k = p.shape[1]
            d[:, np.arange(k), np.arange(k)] = np.inf
            sep = min(sep, float(d.min()))
        print(
            f"| {label} | `{scen}` | {arrived}/{n} | {bad}/{len(SEEDS)} | {contacts} | {sep:.3f} |"
        )
print(f"\n{time.time() - t0:.1f} s")
