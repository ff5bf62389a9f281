"""Learned perception: a Faster R-CNN detector and stacking-relation heads on its features.

The shared parts of the ``vmrn``, ``ggnn_vmrn`` and ``hsrn`` perception plugins:

* :mod:`.backbone`: EfficientNet-Lite0 (ImageNet weights from its pip package) + FPN;
  ResNet-101 + FPN as the paper's backbone for machines with a GPU.
* :mod:`.detector`: torchvision Faster R-CNN with CPU-sized RPN/RoI settings.
* :mod:`.pair_features`: RoIAlign of box i, box j and their union, plus box geometry.
* :mod:`.heads`: the relation heads (OP2L-style VMRN, GGNN-VMRN, HSRN).
* :mod:`.dataset`: the generated split (COCO + scene graph + 5-class pair matrix) as a torch dataset.
* :mod:`.training`: resumable, deterministic training of the detector and of the heads.
* :mod:`.metrics`: VMRN's relation metrics (OR, OP, IA) and mAP through pycocotools.
* :mod:`.model`: the detector and one head, image -> SceneGraph (everything that needs torch).
* :mod:`.readout`: the SRT from pair probabilities, the 3-to-5 class map, the robot-pixel filter.
* :mod:`.plugin`: the three perception plugins, reading the shipped weights in ``weights/``.
* :mod:`.lean_imports`: torchvision without torch's compiler stack (imported first, here).
"""

from . import lean_imports  # noqa: F401  (first: before anything imports torchvision)
