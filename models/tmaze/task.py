"""``tmaze``: build the discrete agent and the T-maze, and measure its trials."""

from __future__ import annotations

import torch

from pcaif import Task
from pcaif.discrete import CategoricalProcess, DiscreteAgent, DiscreteModel, DiscreteSettings, Policies, tmaze
from pcaif.discrete.worlds import TMAZE_LOCATIONS
from pcaif.plotting import save_figure, subplots

from .config import CUE, REWARD, TRIAL_LENGTH, TMazeConfig


class TMazeTask(Task):
    name = "tmaze"
    summary = "discrete T-maze: plan with the expected free energy, visit the cue, then the rewarded arm (sec:dyn_plan)"
    config_cls = TMazeConfig

    def _world(self, context_left: float):
        c = self.cfg
        return tmaze(c.reward_probability, c.cue_validity, c.reward_preference, context_left)

    def build(self):
        cfg = self.cfg
        agent_world, true_world = self._world(0.5), self._world(cfg.context_left_probability)
        if cfg.learn_D:
            pD = [agent_world.D[0], torch.full_like(agent_world.D[1], cfg.d0)]  # the start is known; the context is learned
            model = DiscreteModel(agent_world.A, agent_world.B, agent_world.C, pD=pD)
        else:
            model = DiscreteModel(agent_world.A, agent_world.B, agent_world.C, agent_world.D)
        settings = DiscreteSettings(
            gamma=cfg.gamma, action_selection=cfg.action_selection, action_precision=cfg.action_precision, learn_D=cfg.learn_D
        )
        policies = Policies.enumerate(model.num_controls, cfg.horizon)
        agent = DiscreteAgent(
            model,
            policies,
            agent_world.modalities,
            factors=agent_world.factors,
            settings=settings,
            batch_size=cfg.batch_size,
            seed=cfg.seed,
        )
        process = DiscreteModel(true_world.A, true_world.B, None, true_world.D, device=cfg.device)
        plant = CategoricalProcess(
            process, true_world.modalities, true_world.factors, batch_size=cfg.batch_size, trial_length=TRIAL_LENGTH
        )
        return agent, plant

    def step_metrics(self, t, out, obs, info):
        return {"reward": (info["reward"] == REWARD).float()}

    def _trials(self, data) -> dict[str, torch.Tensor]:
        """Per complete trial ``(K, B)``: location after each move, the context, the reward after the second."""
        k = data["info/location"].shape[0] // TRIAL_LENGTH
        view = lambda key: data[f"info/{key}"][: k * TRIAL_LENGTH].unflatten(0, (k, TRIAL_LENGTH))  # noqa: E731
        loc, ctx, rew = view("location"), view("context"), view("reward")
        return {"first": loc[:, 0], "second": loc[:, 1], "context": ctx[:, 1], "reward": rew[:, 1]}

    def metrics(self, data):
        tr = self._trials(data)
        if tr["first"].numel() == 0:
            return {"trials": 0}
        cue_first = tr["first"] == CUE
        correct = tr["second"] == 1 + tr["context"]  # arm 1 pays in context 0, arm 2 in context 1
        return {
            "trials": int(tr["first"].shape[0]),
            "cue_first_fraction": float(cue_first.float().mean()),
            "cue_then_reward_arm_fraction": float((cue_first & correct).float().mean()),
            "reward_rate": float((tr["reward"] == REWARD).float().mean()),
        }

    def plot(self, data, out_dir):
        states = data["mu_x/states"][:, 0]  # (T, 4 + 2): location then context marginals
        fig, ax = subplots(3, figsize=(7, 6))
        after = range(1, len(states) + 1)  # info at step t is the state after action t, seen at t + 1
        ax[0].step(after, data["info/location"][:, 0], where="post", label="location")
        ax[0].set_yticks(range(len(TMAZE_LOCATIONS)), TMAZE_LOCATIONS)
        ax[1].plot(states[:, 4], label="q(context = left)")
        ax[1].step(after, 1 - data["info/context"][:, 0].float(), "--", where="post", label="context is left")
        ax[1].set_ylim(-0.05, 1.05)
        ax[2].plot(data["mu_x/expected_free_energy"][:, 0].min(-1).values, label="min_π G")
        ax[2].set_xlabel("step")
        for a in ax:
            a.legend(loc="best", fontsize=7)
        return [save_figure(fig, out_dir, "tmaze.png")]
