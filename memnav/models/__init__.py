"""Models (ResNet18 encoders, augmentation, reachability network, memory, policy).

Arrives with the stage 1 and stage 2 issues; the simulator in ``memnav.envs`` comes first.
"""
