# Scene sources for stage 2: pass after a PPO config, e.g.
#   python -m memnav.lit fit --config configs/ppo/cpu.yaml --config configs/ppo/variants/ep_memory.yaml --config configs/scenes/ppo_shipped.yaml
# (same source forms as configs/scenes/reachability_shipped.yaml). evaluation.source replaces
# the val/test split in validate/test; the episodes are drawn from these scenes the same way.
model:
  init_args:
    task:
      scenes: [assets/scenes/apartment.json, assets/scenes/corridor_house.json, assets/scenes/house_seed3.glb]
    evaluation:
      source: [assets/scenes/studio.json, assets/scenes/two_rooms.xml]
