"""``learn_kinematics``: recover the limb lengths of a 4-DoF arm from noisy samples (a training task)."""

from __future__ import annotations

from pcaif import Task
from train.learn_kinematics import LearnKinematicsConfig, train


class LearnKinematicsTask(Task):
    name = "learn_kinematics"
    summary = "learn limb lengths from proprioceptive angles and observed positions (training)"
    config_cls = LearnKinematicsConfig
    trains = True

    def train(self, out_dir, progress=None):
        return train(self.cfg, out_dir, progress=progress is not False)
