"""HP-Student core (ROS-free): normalisation, reward, replay buffer, DDPG/TD3 agent, background learner,
checkpoints.

Units, once: the agent sees normalised observations ``o_n`` (see :mod:`.normalization`) and acts in the
unit action space ``u in [-1, 1]^6``; the replay buffer stores exactly those, for student and teacher
tuples alike. Physical actions ``a = scale * u`` exist only at the boundary (``ActionNormalizer``).

Submodules are imported on demand (``agent``, ``learner`` and ``checkpoint`` import torch; the others do not).
"""
