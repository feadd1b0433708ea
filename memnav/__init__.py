"""memnav: memory-augmented RL for image-goal navigation on procedural MuJoCo houses.

Data flow: seed -> ``envs.layout`` (HouseSpec) -> ``envs.builder`` (MuJoCo model) ->
``envs.render`` (panorama) -> env -> model -> loss.
"""

__version__ = "0.1.0"
