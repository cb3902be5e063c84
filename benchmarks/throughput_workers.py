"""Worker programs of ``benchmarks/env_throughput.py``: VMAS and MPE2, each run with
``python -c`` in its own interpreter (and venv), printing one JSON line.

VMAS ``navigation`` (3 agents, CPU, one torch thread) steps random actions in
``[-1, 1]`` and resets the copies that are done; every agent of every copy is
stepped (VMAS agents do not finish), so all its robot-steps are live. MPE2
``simple_spread`` steps the live agents of one env.
"""

_RSS = """
def rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20
"""

VMAS_WORKER = (
    "import json, os, sys, time\n"
    + _RSS
    + """
import torch
torch.set_num_threads(1)
import vmas
num_envs, seconds = int(sys.argv[1]), float(sys.argv[2])
base = rss_mb()
env = vmas.make_env("navigation", num_envs=num_envs, device="cpu", continuous_actions=True,
                    n_agents=3, max_steps=100, seed=0)
env.reset()
g = torch.Generator().manual_seed(0)
acts = [torch.rand((8, num_envs, 2), generator=g) * 2 - 1 for _ in env.agents]
steps = 0
cpu0, t0 = time.process_time(), time.perf_counter()
while True:
    _, _, dones, _ = env.step([a[steps % 8] for a in acts])
    steps += 1
    if dones.all():  # navigation's episodes end together at max_steps with random actions
        env.reset()
    elif dones.any():
        for i in torch.nonzero(dones).flatten().tolist():
            env.reset_at(i)
    if steps % 16 == 0 and time.perf_counter() - t0 > seconds:
        break
dt = time.perf_counter() - t0
n = len(env.agents)
print(json.dumps({"num_envs": num_envs, "agents": n, "env_steps_per_s": steps * num_envs / dt,
    "robot_steps_per_s": steps * num_envs * n / dt, "calls_per_s": steps / dt,
    "cpu_share": (time.process_time() - cpu0) / dt,
    "robot_steps_per_cpu_s": steps * num_envs * n / (time.process_time() - cpu0),
    "rss_mb": rss_mb() - base,
    "vmas": vmas.__version__, "torch": torch.__version__}))
"""
)

MPE_WORKER = (
    "import json, os, sys, time\n"
    + _RSS
    + """
import numpy as np
try:
    from mpe2 import simple_spread_v4 as spread
except ImportError:
    from mpe2 import simple_spread_v3 as spread
n_agents, seconds = int(sys.argv[1]), float(sys.argv[2])
env = spread.parallel_env(N=n_agents, continuous_actions=True, max_cycles=25)
env.reset(seed=0)
agents = list(env.possible_agents)
low = np.array([env.action_space(a).low for a in agents], dtype=np.float32)
high = np.array([env.action_space(a).high for a in agents], dtype=np.float32)
block = np.random.default_rng(0).uniform(low, high, (4096, *low.shape)).astype(np.float32)
steps = live = 0
cpu0, t0 = time.process_time(), time.perf_counter()
while True:
    if not env.agents:
        env.reset()
    row = block[steps % 4096]
    acts = {a: row[i] for i, a in enumerate(agents) if a in env.agents}
    live += len(acts)
    env.step(acts)
    steps += 1
    if steps % 64 == 0 and time.perf_counter() - t0 > seconds:
        break
dt = time.perf_counter() - t0
print(json.dumps({"agents": n_agents, "env": spread.__name__, "env_steps_per_s": steps / dt,
    "robot_steps_per_s": live / dt, "cpu_share": (time.process_time() - cpu0) / dt,
    "robot_steps_per_cpu_s": live / (time.process_time() - cpu0)}))
"""
)

__all__ = ["MPE_WORKER", "VMAS_WORKER"]
