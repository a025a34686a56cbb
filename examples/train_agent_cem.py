"""Train a small agent on the native vector environment with the cross-entropy method.

    python examples/train_agent_cem.py [--generations 25] [--population 64] [--out curve.png]

The agent is a linear policy in numpy, a residual torque over the paper's PD
controller (eq. 1) on its cyclic line with 0.5 kg in the hand::

    tau_agent = W f + b   [N m]
    f = (endpoint - target [m], target velocity [m/s], joint velocities [rad/s])

Each generation draws ``--population`` policies from a Gaussian, evaluates
all of them at once as the lanes of one ``tacitarm/LineReach-v0`` vector
environment (one compiled call steps every lane), keeps the best fifth and
refits the Gaussian to them. The reward is the environment's: minus the
weighted squared error and energy of each 10 ms interval. The figure shows
the mean and the best return of each generation, and the zero policy (PD
alone) for reference. Seeded: the same seed gives the same curve.

Any Gymnasium agent library works on the same environments; see the docs'
page "Step by step: sessions and Gymnasium".
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import tacitarm.envs  # noqa: F401  (registers the ids)

N_FEATURES = 7  # endpoint error (2), target velocity (2), joint velocities (3)
N_JOINTS = 3


def features(obs: np.ndarray) -> np.ndarray:
    """The policy's inputs from observations of shape (N, 12) (see tacitarm.envs)."""
    n = N_JOINTS
    err = obs[:, 2 * n : 2 * n + 2] - obs[:, 2 * n + 2 : 2 * n + 4]
    return np.concatenate([err, obs[:, 2 * n + 4 : 2 * n + 6], obs[:, n : 2 * n]], axis=1)


def evaluate(envs, params: np.ndarray, episode_steps: int, seed: int) -> np.ndarray:
    """The return of each policy (one a lane) over one episode."""
    W = params[:, : N_FEATURES * N_JOINTS].reshape(-1, N_JOINTS, N_FEATURES)
    b = params[:, N_FEATURES * N_JOINTS :]
    obs, _ = envs.reset(seed=seed)
    total = np.zeros(params.shape[0])
    alive = np.ones(params.shape[0], dtype=bool)
    for _ in range(episode_steps):
        action = np.einsum("lij,lj->li", W, features(obs)) + b
        obs, reward, terminated, truncated, _ = envs.step(action)
        total += np.where(alive, reward, 0.0)
        alive &= ~(terminated | truncated)
        if not alive.any():
            break
    return total


def train(generations: int, population: int, episode_s: float, seed: int):
    """Cross-entropy method; returns (mean returns, best returns, return of the zero policy)."""
    envs = gym.make_vec(
        "tacitarm/LineReach-v0",
        num_envs=population,
        vectorization_mode="vector_entry_point",
        action="residual",
        base_controller="pd",
        load_kg=0.5,
        episode_s=episode_s,
        max_torque=2.0,
    )
    steps = round(episode_s / envs.unwrapped.config.control_interval_s)
    dim = N_FEATURES * N_JOINTS + N_JOINTS
    rng = np.random.default_rng(seed)
    mean, std = np.zeros(dim), np.full(dim, 0.5)
    elite = max(2, population // 5)
    zero = evaluate(envs, np.zeros((population, dim)), steps, seed)[0]
    means, bests = [], []
    for _ in range(generations):
        params = mean + std * rng.standard_normal((population, dim))
        returns = evaluate(envs, params, steps, seed)
        order = np.argsort(returns)[::-1][:elite]
        mean = params[order].mean(axis=0)
        std = params[order].std(axis=0) + 0.01
        means.append(float(returns.mean()))
        bests.append(float(returns[order[0]]))
    envs.close()
    return np.array(means), np.array(bests), float(zero)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generations", type=int, default=25)
    ap.add_argument("--population", type=int, default=64)
    ap.add_argument("--episode", type=float, default=4.0, help="episode length [s]")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="write the learning curve to this image")
    args = ap.parse_args()
    means, bests, zero = train(args.generations, args.population, args.episode, args.seed)
    print(f"{'generation':>10} {'mean return':>12} {'best return':>12}")
    for g, (m, b) in enumerate(zip(means, bests, strict=True), start=1):
        print(f"{g:>10} {m:>12.4f} {b:>12.4f}")
    print(f"PD alone (zero policy): {zero:.4f}")
    if args.out:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(5, 3.2))
        gens = np.arange(1, len(means) + 1)
        ax.plot(gens, means, label="mean of the population")
        ax.plot(gens, bests, label="best of the population")
        ax.axhline(zero, color="k", ls="--", lw=1, label="PD alone")
        ax.set_xlabel("generation")
        ax.set_ylabel("return of a 4 s episode")
        ax.legend(frameon=False)
        fig.tight_layout()
        fig.savefig(args.out, dpi=120)
        print(f"learning curve written to {args.out}")


if __name__ == "__main__":
    main()
