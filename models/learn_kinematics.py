"""``learn_kinematics``: recover the limb lengths of a 4-DoF arm from noisy samples (a training task)."""

from __future__ import annotations

from pcaif import Task
from train.learn_kinematics import LearnKinematicsConfig, prepare, train


class LearnKinematicsTask(Task):
    name = "learn_kinematics"
    summary = "learn limb lengths from proprioceptive angles and observed positions (training)"
    config_cls = LearnKinematicsConfig
    trains = True

    training = None  #: the data, checkpoint and model read by :meth:`prepare`

    def prepare(self):
        self.training = prepare(self.cfg)

    def progress(self):
        return {} if self.training is None else self.training.progress()

    def train(self, out_dir, progress=None):
        if self.training is None:
            self.prepare()
        return train(self.cfg, out_dir, progress=progress, training=self.training)
