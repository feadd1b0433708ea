import subprocess
import sys
from pathlib import Path

import torch

SCRIPT = '''
import sys, torch, lightning as L
from memnav.lit.ppo import PPOModule

class Dump(L.Callback):
    def on_train_end(self, trainer, module):
        flat = torch.cat([p.detach().flatten() for p in module.policy.parameters()])
        scenes = sorted({s for g in module._collector.groups for s in g.acting.scenes})
        torch.save({"params": flat, "env_steps": module.env_steps, "scenes": scenes},
                   f"{sys.argv[1]}/rank{trainer.global_rank}.pt")

if __name__ == "__main__":
    torch.manual_seed(0)
    m = PPOModule(model=dict(backbone="small", size=32, hidden=32, augment=True),
                  ppo=dict(num_envs=2, rollout_steps=6, ppo_epochs=1, num_minibatches=2),
                  task=dict(train_scenes=4, episodes_per_scene=2, difficulties=("easy",),
                            max_steps=4),
                  workers=dict(vector_context="sync"))
    trainer = L.Trainer(accelerator="cpu", devices=2, strategy="ddp", max_steps=4, logger=False,
                        enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[Dump()])
    trainer.fit(m)
'''


def _run_two_ranks(tmp_path: Path, script: str, prefix: str) -> tuple[dict, dict]:
    """Runs ``script`` (which launches a 2-rank DDP trainer) with ``tmp_path`` as its
    argument; returns what each rank saved to ``tmp_path / f"{prefix}{rank}.pt"``."""
    path = tmp_path / f"{prefix}run.py"
    path.write_text(script)
    proc = subprocess.run([sys.executable, str(path), str(tmp_path)], capture_output=True,
                          text=True, timeout=600, cwd=Path(__file__).parents[1])
    assert proc.returncode == 0, proc.stderr[-3000:]
    return tuple(torch.load(tmp_path / f"{prefix}{k}.pt") for k in (0, 1))


def test_two_rank_ddp_keeps_parameters_identical(tmp_path):
    r0, r1 = _run_two_ranks(tmp_path, SCRIPT, "rank")
    assert torch.equal(r0["params"], r1["params"]), "DDP all-reduce keeps ranks in sync"
    assert r0["env_steps"] == r1["env_steps"] == 2 * 6 * 2  # same number of updates each
    assert not set(r0["scenes"]) & set(r1["scenes"]), "each rank has its own houses"
    # and training moved them away from the (shared) initialisation
    torch.manual_seed(0)
    from memnav.lit.ppo import PPOModule

    init = PPOModule(model=dict(backbone="small", size=32, hidden=32),
                     ppo=dict(num_envs=2, num_minibatches=2), task=dict(train_scenes=4))
    flat = torch.cat([p.detach().flatten() for p in init.policy.parameters()])
    assert not torch.equal(flat, r0["params"])


IL_SCRIPT = '''
import os, sys, torch, lightning as L
from memnav.lit.imitation import ImitationModule

class Dump(L.Callback):
    def on_train_end(self, trainer, module):
        flat = torch.cat([p.detach().flatten() for p in module.policy.parameters()])
        eps = module.dataset.episodes()
        torch.save({"params": flat, "path": str(module.dataset.path),
                    "scenes": sorted({r.scene_id for r in eps}),
                    "rounds": sorted({r.round for r in eps}), "steps": trainer.global_step},
                   f"{sys.argv[1]}/il_rank{trainer.global_rank}.pt")

if __name__ == "__main__":
    torch.manual_seed(0)
    m = ImitationModule(model=dict(backbone="small", size=16, hidden=32, head_hidden=32,
                                   augment=True),
                        # rank 1 (LOCAL_RANK set by Lightning's launcher) has one more
                        # episode, so one more batch an epoch than rank 0
                        imitation=dict(episodes=3 + int(os.environ.get("LOCAL_RANK", 0)),
                                       dagger_rounds=1,
                                       dagger_episodes=2, epochs_per_round=1, batch_size=1,
                                       collect_workers=2, data_root=sys.argv[1] + "/data"),
                        task=dict(train_scenes=4, episodes_per_scene=4, difficulties=["easy"],
                                  max_steps=8),
                        workers=dict(vector_context="sync"))
    trainer = L.Trainer(accelerator="cpu", devices=2, strategy="ddp", max_epochs=-1,
                        logger=False, enable_checkpointing=False, enable_progress_bar=False,
                        enable_model_summary=False, callbacks=[Dump()])
    trainer.fit(m)
'''


def test_two_rank_imitation_collects_per_rank_and_stays_in_sync(tmp_path):
    """Under DDP each rank collects its own houses into its own dataset, both take as many
    optimiser steps (a MIN all-reduce of their batch counts: without it the rank with more
    episodes would wait forever in an all-reduce), and their weights stay identical."""
    r0, r1 = _run_two_ranks(tmp_path, IL_SCRIPT, "il_rank")
    assert torch.equal(r0["params"], r1["params"]), "DDP all-reduce keeps ranks in sync"
    assert r0["path"] != r1["path"], "each rank writes its own dataset"
    assert r0["scenes"] and r1["scenes"] and not set(r0["scenes"]) & set(r1["scenes"])
    assert r0["rounds"] == r1["rounds"] == [0, 1]  # the expert's round and one DAgger round
    # 3 vs 4 expert episodes then 2 DAgger episodes each, one per batch: 3 + 5 steps each
    assert r0["steps"] == r1["steps"] == 8
