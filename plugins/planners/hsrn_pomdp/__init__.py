"""hsrn_pomdp: the POMDP planner of paper IV-D (Table II row "HSRN-POMDP").

Modules, in import order (each imports only those before it):
- ``belief.py``: the factored belief of the scene and of one call's targets;
- ``outcomes.py``: the grasps a task already tried; ``tracking.py``: the belief over the looks;
  ``sampling.py``: sampled SRTs for the sampled-SRT choice;
- ``model.py``: the POMDP model (eq. 4 reward, transition and observation of a grasp);
- ``search.py``: the expectimax look-ahead that turns belief and model into a decision chain;
- ``planner.py``: the planner plugin, :class:`HsrnPomdpPlanner`.

Paper vs ours, in short:
- paper: belief, actions (2N + 1), transition, observation, eq. 4 reward, the leaf-to-root
  group procedure with its descendant hash table, belief tracking (eq. 5);
- ours: the exact look-ahead over carry cuts, the accident and child-alone / drag terms, learning
  from the task's failed grasps and the optional sampled-SRT choice (each module says more).
"""

from .model import RewardModel
from .planner import HsrnPomdpPlanner
from .search import PomdpDecision

__all__ = ["HsrnPomdpPlanner", "PomdpDecision", "RewardModel"]
