"""Evaluation protocols as files (``configs/eval/NAME.yaml``): which episodes every method is
scored on. A protocol names the split, the first ``scenes`` houses of it, the
``episodes_per_scene`` consecutive episodes of each (difficulty bins round robin), the
step limit and the episode stream's seed; ``lit_overrides`` and ``eval_flags`` turn it
into the options of ``python -m memnav.lit test|validate`` and of ``python -m memnav.eval``,
so a policy and the baselines see the same episodes.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from pathlib import Path

from memnav.config_files import ROOT, read_yaml

PROTOCOLS = ROOT / "configs" / "eval"
DIFFICULTIES = ("easy", "medium", "hard", "extra")


@dataclass(frozen=True)
class Protocol:
    name: str
    split: str
    """val or test (train for checks on training houses)."""
    scenes: int
    """The first this many houses of the split."""
    episodes_per_scene: int
    """Consecutive episodes per house (the long-term memory persists over them)."""
    difficulties: tuple[str, ...] = DIFFICULTIES
    """Bins, round robin."""
    max_steps: int = 500
    """Episode step limit, for every method."""
    seed: int = 0
    """The episode stream's seed (and a sampled policy's)."""
    allow_sliding: bool = True
    """Blocked moves slide along obstacles (the paper's and Habitat's default); False: they
    do not happen (``MotionConfig.allow_sliding``), on the same episodes."""

    @property
    def episodes(self) -> int:
        return self.scenes * self.episodes_per_scene

    @property
    def subcommand(self) -> str:
        """The ``memnav.lit`` subcommand that scores on this split."""
        return {"test": "test", "val": "validate"}.get(self.split, "test")

    def key(self) -> dict:
        """What the results depend on (the name does not; sliding on, the default, is left
        out, so the protocols from before the option keep their key)."""
        return {k: v for k, v in asdict(self).items()
                if k != "name" and not (k == "allow_sliding" and v)}

    def lit_overrides(self) -> list[str]:
        return ["--model.evaluation.scenes", str(self.scenes),
                "--model.evaluation.episodes_per_scene", str(self.episodes_per_scene),
                "--model.evaluation.difficulties", "[" + ",".join(self.difficulties) + "]",
                "--model.evaluation.max_steps", str(self.max_steps),
                "--model.evaluation.seed", str(self.seed),
                *([] if self.allow_sliding else ["--model.evaluation.allow_sliding", "false"])]

    def write(self, folder: Path) -> Path:
        """This protocol as ``folder/NAME.yaml`` (its fields; the file's stem is its name):
        what another process reads back with ``load_protocol``."""
        import yaml

        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"{self.name}.yaml"
        path.write_text(yaml.safe_dump({k: list(v) if isinstance(v, tuple) else v
                                        for k, v in self.key().items()}, sort_keys=False))
        return path

    def eval_flags(self) -> list[str]:
        return ["--split", self.split, "--scenes", str(self.scenes), "--episodes-per-scene",
                str(self.episodes_per_scene), "--difficulties", *self.difficulties,
                "--max-steps", str(self.max_steps), "--seed", str(self.seed),
                *([] if self.allow_sliding else ["--no-sliding"])]


def list_protocols() -> list[str]:
    return sorted(p.stem for p in PROTOCOLS.glob("*.yaml"))


def load_protocol(name: str | Path) -> Protocol:
    """A protocol by name (``configs/eval/NAME.yaml``) or path; errors name file and field."""
    path = Path(name)
    if not (path.suffix in (".yaml", ".yml") and path.is_file()):
        path = PROTOCOLS / f"{name}.yaml"
    if not path.is_file():
        raise ValueError(f"protocol {name}: no such protocol (configs/eval/: "
                         f"{', '.join(list_protocols()) or 'none'})")
    data = read_yaml(path, "an evaluation protocol")
    known = {f.name for f in fields(Protocol)} - {"name"}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"{path}: unknown field(s) {sorted(unknown)}; expected {sorted(known)}")
    missing = {"split", "scenes", "episodes_per_scene"} - set(data)
    if missing:
        raise ValueError(f"{path}: missing field(s) {sorted(missing)}")
    if data["split"] not in ("train", "val", "test"):
        raise ValueError(f"{path}: split: expected train, val or test, got {data['split']!r}")
    for k in ("scenes", "episodes_per_scene", "max_steps"):
        v = data.get(k, 1)
        if not (isinstance(v, int) and not isinstance(v, bool) and v > 0):
            raise ValueError(f"{path}: {k}: expected a positive integer, got {v!r}")
    diffs = tuple(data.get("difficulties", DIFFICULTIES))
    bad = [d for d in diffs if d not in DIFFICULTIES]
    if bad or not diffs:
        raise ValueError(f"{path}: difficulties: expected some of {', '.join(DIFFICULTIES)}, "
                         f"got {list(diffs)}")
    return Protocol(path.stem, **{**data, "difficulties": diffs})
