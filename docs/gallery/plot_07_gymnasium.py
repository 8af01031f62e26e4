"""
A Gymnasium rollout
===================

``musculo/CenterOut-v0``: reach one of eight targets around (0, 0.3) m with
the camera 0.3 s late and gravity in the plane. The paper's controller, as
a policy on the observations, stands where a learned one would. Needs
``pip install "musculo[gym]"``.
"""

import gymnasium
import matplotlib.pyplot as plt
import numpy as np

import musculo.envs

env = gymnasium.make("musculo/CenterOut-v0", proprioception=True)
policy = musculo.envs.PaperPolicy(env)
obs, info = env.reset(seed=0)
policy.reset()
seen, rewards, done = [obs[:2]], [], False
while not done:
    obs, reward, terminated, truncated, info = env.step(policy(obs))
    seen.append(obs[:2])
    rewards.append(reward)
    done = terminated or truncated
seen = np.array(seen)
target = obs[6:8]

fig, (path, gain) = plt.subplots(1, 2, figsize=(9.0, 4.0), layout="constrained")
path.plot(seen[:, 0], seen[:, 1], label="end point, as the camera sees it")
path.plot(*target, "*", ms=12, label="target")
path.set_aspect("equal")
path.set_xlabel("x (m)")
path.set_ylabel("y (m)")
path.legend(fontsize="small")
gain.plot(np.cumsum(rewards))
gain.set_xlabel("step (1 ms)")
gain.set_ylabel("return so far")
print(f"return {sum(rewards):.1f} over {len(rewards)} steps")
