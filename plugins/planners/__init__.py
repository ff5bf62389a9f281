"""Planner plugins (docs/design.md section 1, 5.2, 5.3).

- ``traversal``: the VMRN baseline, one object per grasp;
- ``hsrn_greedy``: the paper's HSRN row, grasp the parent of stable support on the most likely SRT;
- ``hsrn_pomdp``: the paper's POMDP planner over the factored belief;
- :mod:`.principle`: the reference principle (U, carried relation, AOS, chain checker, AR_f/AR_w);
- :mod:`.scene_generator`, :mod:`.noise`, :mod:`.evaluation`: the Table II evaluation.
"""
