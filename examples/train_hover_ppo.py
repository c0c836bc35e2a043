"""Train Stable-Baselines3 PPO on ``QuadrotorHover-v0`` and evaluate the hover it learned.

Needs the ``rl`` extra (``pip install 'quadsim[rl]'``: stable-baselines3 and PyTorch). Run::

    python examples/train_hover_ppo.py --timesteps 300000

It prints the evaluation over 10 seeded episodes: mean return, mean position RMSE and mean
final position error. The benchmark figure in docs/environments.md came from this command.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import quadsim  # noqa: F401  (registers the environments)


def _sb3():
    try:
        import stable_baselines3
        from stable_baselines3.common.env_util import make_vec_env
    except ImportError as exc:
        raise ImportError("this example needs the 'rl' extra: pip install 'quadsim[rl]'") from exc
    return stable_baselines3, make_vec_env


def evaluate(model, episodes: int = 10, seed: int = 1000) -> dict[str, float]:
    """Fly the deterministic policy for ``episodes`` seeded episodes; return mean figures."""
    env = gym.make("QuadrotorHover-v0")
    returns, rmses, finals, lengths = [], [], [], []
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        total, errors, done = 0.0, [], False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            errors.append(info["position_error"])
            done = terminated or truncated
        returns.append(total)
        rmses.append(float(np.sqrt(np.mean(np.square(errors)))))
        finals.append(errors[-1])
        lengths.append(len(errors))
    return {
        "mean_return": float(np.mean(returns)),
        "mean_position_rmse_m": float(np.mean(rmses)),
        "mean_final_error_m": float(np.mean(finals)),
        "mean_episode_steps": float(np.mean(lengths)),
    }


def main(argv: list[str] | None = None) -> dict[str, float]:
    """Train, evaluate and print; return the evaluation figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=int, default=300_000, help="PPO training steps")
    parser.add_argument("--seed", type=int, default=0, help="seed of PPO and the envs")
    parser.add_argument("--envs", type=int, default=8, help="parallel training envs")
    parser.add_argument("--episodes", type=int, default=10, help="evaluation episodes")
    args = parser.parse_args(argv)
    sb3, make_vec_env = _sb3()
    import torch

    torch.set_num_threads(1)
    vec_env = make_vec_env("QuadrotorHover-v0", n_envs=args.envs, seed=args.seed)
    model = sb3.PPO(
        "MlpPolicy", vec_env, n_steps=512, batch_size=512, learning_rate=3e-4, gamma=0.99,
        gae_lambda=0.95, ent_coef=0.0, seed=args.seed, device="cpu", verbose=0,
    )  # fmt: skip
    start = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    wall = time.perf_counter() - start
    figures = evaluate(model, episodes=args.episodes)
    print(f"PPO on QuadrotorHover-v0: {args.timesteps} steps in {wall:.0f} s (seed {args.seed})")
    for name, value in figures.items():
        print(f"  {name}: {value:.3f}")
    return figures


if __name__ == "__main__":
    main()
