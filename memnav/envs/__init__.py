"""The simulator: procedural houses, their MuJoCo models and panoramic rendering.

Modules, in data-flow order: ``materials`` (texture bank), ``house`` (HouseSpec + JSON),
``furniture`` (primitive compositions), ``layout`` (seed -> HouseSpec), ``builder``
(HouseSpec -> MjModel), ``gl`` (offscreen GL backends), ``render`` (panoramas),
``preview`` (CLI). Importing this package does not import MuJoCo or create GL contexts.
"""
