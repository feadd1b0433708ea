"""The simulator: procedural houses, their MuJoCo models and panoramic rendering.

Modules, in data-flow order: ``materials`` (texture bank), ``house`` (HouseSpec + JSON),
``furniture`` (primitive compositions), ``layout`` (seed -> HouseSpec), ``builder``
(HouseSpec -> MjModel), ``gl`` (offscreen GL backends), ``render`` (panoramas),
``preview`` (CLI). Importing this package does not import MuJoCo or create GL contexts.
"""

from gymnasium.envs.registration import register as _register

_register(id="memnav/ImageNav-v0", entry_point="memnav.envs.imagenav:ImageNavEnv")
