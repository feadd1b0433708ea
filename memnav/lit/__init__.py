"""Lightning training (reachability LightningModule, DD-PPO loop, ``python -m memnav.lit``).

Arrives with the stage 1 issue; until then ``make fit`` previews a house.
"""
