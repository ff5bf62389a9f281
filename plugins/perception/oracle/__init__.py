"""Oracle perception: the simulator's ground truth, corrupted by a perception noise model.

PRIVILEGED: this plugin does not look at the image.  It asks the robot plugin's ground-truth
channel (``robot/ground_truth``) for the true objects, boxes and stacking relations of the scene
as the camera currently sees it, then passes them through perception's noise model
(:mod:`plugins.perception.noise`, which the planner evaluation uses too: flipped stable/weak,
missed and phantom relations, missed detections, calibrated pair probabilities).  It is the
privileged reference against the learned VMRN / HSRN plugins, and every report that uses it
says so.
"""

from __future__ import annotations

import numpy as np

from executive.messages import Observation, SceneGraph
from executive.plugins import PeerCalls, PerceptionPlugin, PluginError
from ..noise import NOISE_LEVELS, observe


class OraclePerception(PerceptionPlugin):
    """Ground truth through the robot's privileged channel, plus configurable noise.

    PRIVILEGED: reports of runs that use it say so (``Plugin.PRIVILEGED``).

    Options: ``noise`` (one of ``none``, ``light``, ``moderate``, ``heavy``; default
    ``moderate``) and ``seed`` (the noise draws; every perceive call advances it).
    """

    PRIVILEGED = True
    PEER_KINDS = ("robot",)  # robot/ground_truth

    def __init__(self, noise: str = "moderate", seed: int = 0, timeout_s: float = 30.0):
        if noise not in NOISE_LEVELS:
            raise PluginError(f"unknown noise level {noise!r} (levels: {', '.join(NOISE_LEVELS)})")
        self.noise = noise
        self.level = NOISE_LEVELS[noise]
        self.rng = np.random.default_rng(seed)
        self.timeout_s = float(timeout_s)
        self.peers: PeerCalls | None = None

    def bind_peers(self, peers: PeerCalls) -> None:
        self.peers = peers

    def perceive(self, observation: Observation) -> SceneGraph:
        if self.peers is None:
            raise PluginError("oracle perception needs the robot's ground-truth channel (no bus peers bound)")
        truth = self.peers.call("robot", "ground_truth", timeout_s=self.timeout_s)
        return observe(truth, self.level, self.rng)
