"""One rsl-rl PPO learner per hand, stepping shared environments together.

rsl-rl trains one policy per ``OnPolicyRunner``; ArtiGrasp trains one actor-critic per hand on a
shared object (phase 2) or in separate envs (phase 1). This runner reuses rsl-rl's own ``PPO``,
models and rollout storage (one of each per hand) and only owns the rollout loop: every group env
steps once per step with all its hands' actions, and each learner gets its own reward and the
shared dones.

Under torchrun (``multi_gpu_cfg`` from :mod:`src.rl.distributed`) each process holds such a runner
with its own envs; rsl-rl's PPO all-reduces the gradients and :meth:`MultiHandRunner.learn` first
broadcasts rank 0's parameters, as rsl-rl's ``OnPolicyRunner.learn`` does.
"""

from __future__ import annotations

import copy
import time
from collections import defaultdict
from collections.abc import Callable, Sequence

import torch
from omegaconf import DictConfig, OmegaConf
from rsl_rl.algorithms import PPO

from src.mdp.control import ACTION_GROUPS, driven_action_mask
from src.rl.vecenv import HandGroupEnv, HandView


def agent_train_cfg(cfg: DictConfig) -> dict:
    """rsl-rl's train config (a fresh plain dict) from the run config's ``agent`` group: what every
    runner is built with, for training, evaluation and the benchmark alike."""
    train_cfg = OmegaConf.to_container(cfg.agent, resolve=True)
    dist = train_cfg["actor"]["distribution_cfg"]
    dist["std_range"] = tuple(dist["std_range"])
    return train_cfg


def last_linear(actor: torch.nn.Module) -> torch.nn.Linear:
    """The actor's output layer: its rows are the action dims' means."""
    return [m for m in actor.modules() if isinstance(m, torch.nn.Linear)][-1]


def scale_actor_output(actor: torch.nn.Module, gain: float) -> None:
    """Shrink the actor's last linear layer so the initial mean action is ≈ 0.

    Fingers and wrist rotation are residuals on the *current* joints, so any constant output of a
    freshly initialised network integrates over the episode (0.015 rad × 300 steps per unit) and
    drives the hand to its joint limits before learning starts.
    """
    last = last_linear(actor)
    with torch.no_grad():
        last.weight.mul_(gain)
        last.bias.zero_()


def set_action_std(actor: torch.nn.Module, std_by_group: dict[str, float]) -> None:
    """Initial exploration std per action group (``train.action_std``), e.g. a wide wrist push and
    quiet fingers: on a reference-pose residual, finger noise moves the grip and only adds variance
    to the wrist's policy gradient. Needs rsl-rl's scalar std; ``agent.actor.distribution_cfg.std_range``
    still clamps it."""
    unknown = set(std_by_group) - set(ACTION_GROUPS)
    if unknown:
        raise ValueError(f"train.action_std has unknown groups {sorted(unknown)}; groups: {list(ACTION_GROUPS)}")
    std = getattr(actor.distribution, "std_param", None)
    if std is None:
        raise ValueError("train.action_std needs agent.actor.distribution_cfg.std_type=scalar")
    with torch.no_grad():
        for group, value in std_by_group.items():
            std[ACTION_GROUPS[group]] = float(value)


def hold_undriven_actions(actor: torch.nn.Module, driven: Sequence[str]) -> None:
    """Fix the actor's output on the action groups it does not drive (``hand.action_groups``): their
    mean at 0 and their std at its initial value, for good (gradient hooks zero their gradients).

    The env ignores those dims, but PPO's ratio is the product over all 51: Adam's full-size steps on
    their pure-noise gradients move 50 held means within each update, and in our learn_track runs
    that put up to 32 % of the samples outside the clip range where the driven dim alone put 0-17 %,
    so the driven dim lost their gradient. A held dim's log-ratio is now exactly 0."""
    last = last_linear(actor)
    keep = driven_action_mask(driven, device=last.weight.device).float()
    if last.out_features != keep.numel():
        raise ValueError(
            f"hand.action_groups needs a {keep.numel()}-dim actor output, this one has {last.out_features}"
        )
    params = [(last.weight, keep[:, None]), (last.bias, keep)]
    distribution = getattr(actor, "distribution", None)
    for name in ("std_param", "log_std_param"):
        if getattr(distribution, name, None) is not None:
            params.append((getattr(distribution, name), keep))
    with torch.no_grad():
        last.weight.mul_(keep[:, None])
        last.bias.mul_(keep)
    for param, factor in params:
        param.register_hook(lambda grad, factor=factor: grad * factor)


class MultiHandRunner:
    def __init__(
        self,
        groups: Sequence[HandGroupEnv],
        train_cfg: dict,
        device: str = "cpu",
        actor_output_gain: float | None = None,
        multi_gpu_cfg: dict | None = None,
        action_std: dict[str, float] | None = None,
        driven_actions: Sequence[str] | None = None,
        stagger_episodes: bool = False,
    ):
        """``driven_actions``: the action groups the policy drives (``hand.action_groups``; None: all);
        the others are held by :func:`hold_undriven_actions`. ``stagger_episodes``: spread the envs'
        first time-outs over an episode (:meth:`HandGroupEnv.stagger_episodes`, ``train.stagger_episodes``)."""
        self.groups = list(groups)
        self.cfg = train_cfg
        self.device = device
        self.multi_gpu_cfg = multi_gpu_cfg  # None: one process
        self.world_size = int(multi_gpu_cfg["world_size"]) if multi_gpu_cfg else 1
        self.num_steps_per_env = int(train_cfg["num_steps_per_env"])
        self.learners: dict[str, PPO] = {}
        self.group_of: dict[str, HandGroupEnv] = {}
        for group in self.groups:
            for side in group.sides:
                if side in self.learners:
                    raise ValueError(f"the {side} hand appears in two environments; each hand has one learner")
                cfg = copy.deepcopy(train_cfg)  # construct_algorithm writes resolved obs groups into it
                cfg["multi_gpu"] = multi_gpu_cfg
                view = HandView(group, side)
                self.learners[side] = PPO.construct_algorithm(view.get_observations().to(device), view, cfg, device)
                self.group_of[side] = group
                if actor_output_gain is not None:
                    scale_actor_output(self.learners[side].actor, actor_output_gain)
                if action_std:
                    set_action_std(self.learners[side].actor, action_std)
                if driven_actions is not None:
                    hold_undriven_actions(self.learners[side].actor, driven_actions)
        self.iteration = 0  # number of completed iterations
        self.total_steps = 0
        if stagger_episodes:
            for group in self.groups:
                group.stagger_episodes()

    @property
    def sides(self) -> list[str]:
        return list(self.learners)

    def learn(self, num_iterations: int, on_iteration: Callable[[int, dict], None] | None = None) -> None:
        """Run ``num_iterations`` PPO iterations; ``on_iteration(iteration, stats)`` after each one."""
        for alg in self.learners.values():
            alg.train_mode()
            if self.multi_gpu_cfg:
                # Every rank starts from rank 0's weights and normalisers (its own init or the checkpoint all loaded).
                alg.broadcast_parameters()
        obs = {s: self.group_of[s].get_observations()[s].to(self.device) for s in self.sides}
        for _ in range(num_iterations):
            t0 = time.perf_counter()
            logs: dict[str, dict[str, list]] = {s: defaultdict(list) for s in self.sides}
            with torch.inference_mode():
                for _ in range(self.num_steps_per_env):
                    for group in self.groups:
                        actions = {s: self.learners[s].act(obs[s]) for s in group.sides}
                        next_obs, rewards, dones, extras = group.step(
                            {s: a.to(group.device) for s, a in actions.items()}
                        )
                        for s in group.sides:
                            obs[s] = next_obs[s].to(self.device)
                            self.learners[s].process_env_step(
                                obs[s], rewards[s].to(self.device), dones.to(self.device), extras[s]
                            )
                            # Kept as tensors: a .item() per term per step would sync the GPU every step.
                            logs[s]["reward"].append(rewards[s].mean())
                            for k, v in extras[s]["log"].items():
                                logs[s][k].append(v)
                for s in self.sides:
                    self.learners[s].compute_returns(obs[s])
            t1 = time.perf_counter()
            losses = {s: self.learners[s].update() for s in self.sides}
            t2 = time.perf_counter()
            # Env steps of all processes (each rank steps as many envs as this one).
            steps = self.num_steps_per_env * sum(g.num_envs for g in self.groups) * self.world_size
            self.total_steps += steps
            self.iteration += 1
            stats = {
                "time/collect_s": t1 - t0,
                "time/learn_s": t2 - t1,
                "perf/env_steps_per_s": steps / max(t1 - t0, 1e-9),
                "total_steps": self.total_steps,
                # Envs reset so far because their simulation failed (NaN or exploded); training goes on.
                "faults/resets": float(sum(g.fault_resets for g in self.groups)),
            }
            for s in self.sides:
                for k, values in logs[s].items():
                    stats[f"{s}/{k}"] = float(
                        torch.stack([torch.as_tensor(v, dtype=torch.float32) for v in values]).mean()
                    )
                for k, v in losses[s].items():
                    stats[f"{s}/loss/{k}"] = float(v)
                stats[f"{s}/policy/std"] = float(self.learners[s].get_policy().output_std.detach().mean())
                stats[f"{s}/policy/learning_rate"] = float(self.learners[s].learning_rate)
            if on_iteration is not None:
                on_iteration(self.iteration, stats)

    # ------------------------------------------------------------------ persistence
    def state_dicts(self, infos: dict | None = None) -> dict[str, dict]:
        out = {}
        for s, alg in self.learners.items():
            state = alg.save()
            state["iter"] = self.iteration
            state["infos"] = {**(infos or {}), "side": s, "total_steps": self.total_steps}
            out[s] = state
        return out

    def load_state_dicts(self, states: dict[str, dict], load_cfg: dict | None = None, strict: bool = True) -> None:
        """Load per-hand rsl-rl states; ``load_cfg`` as rsl-rl's (actor, critic, optimizer, iteration)."""
        missing = [s for s in self.sides if s not in states]
        if missing:
            raise KeyError(f"checkpoint has no policy for hands {missing} (has {sorted(states)})")
        restore_iteration = False
        for s in self.sides:
            restore_iteration |= bool(self.learners[s].load(states[s], load_cfg, strict))
        if restore_iteration:
            first = states[self.sides[0]]
            self.iteration = int(first["iter"])
            self.total_steps = int((first.get("infos") or {}).get("total_steps", 0))

    def set_learning_rate(self, learning_rate: float) -> None:
        """Every learner's learning rate from now on (rsl-rl's load restores the checkpoint's with the optimiser)."""
        for alg in self.learners.values():
            alg.learning_rate = float(learning_rate)
            for group in alg.optimizer.param_groups:
                group["lr"] = float(learning_rate)

    def inference_policies(self) -> dict[str, torch.nn.Module]:
        policies = {}
        for s, alg in self.learners.items():
            alg.eval_mode()
            policies[s] = alg.get_policy()
        return policies
