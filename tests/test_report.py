"""The results report: tables built from the kept episodes files and their provenance."""

import json
import shlex
from pathlib import Path

import pytest

from memnav.eval.episodes_file import write_episodes
from memnav.eval.report import (REGISTRY, UNTRAINED, build, command_args, load_row, placed,
                                report)

ROOT = Path(__file__).resolve().parents[1]


def test_the_committed_docs_are_what_the_report_builds():
    """CI's check: docs/results.md and the README hold exactly the report's tables."""
    problems, written = report(ROOT, check=True)
    assert problems == [] and written == []
    readme, results = (placed((ROOT / f).read_text()) for f in ("README.md", "docs/results.md"))
    assert readme["summary"] == build(ROOT)["summary"]  # the README's table is the report's
    assert "test400" in results


def test_every_command_a_row_shows_plans_its_recipe(tmp_path, capsys):
    """Each row's command is a recipe run that the runner plans (``--dry-run``)."""
    from memnav.recipes.__main__ import main

    import yaml

    registry = yaml.safe_load((ROOT / REGISTRY).read_text())
    seen = set()
    for spec in registry["tables"].values():
        for entry in spec["rows"] + spec.get("references", []):
            args = command_args(load_row(entry, ROOT, "test").provenance)
            if args is None or tuple(args) in seen:
                continue
            seen.add(tuple(args))
            assert main([*args, "--dry-run", "--out", str(tmp_path)]) == 0
            shown = [c for c in build(ROOT)["test400"].split("`")
                     if c.startswith("python -m memnav.recipes")]
            assert "python -m memnav.recipes " + shlex.join(args) in shown
    assert len(seen) >= 5 and "stage1" in capsys.readouterr().out


def test_every_evaluation_command_a_row_shows_parses():
    """The untrained agents' rows show a ``memnav.eval run`` command: memnav.eval's own parser
    takes it, its agent is one ``run`` knows and its protocol a config that loads."""
    from memnav.eval.__main__ import parser
    from memnav.eval.protocol import load_protocol
    from memnav.eval.run import parse_agent

    shown = {c for table in build(ROOT).values() for c in table.split("`")
             if c.startswith("python -m memnav.eval run")}
    assert len(shown) >= 2  # the oracle and the blind walker on test400
    for cmd in shown:
        args = parser().parse_args(shlex.split(cmd)[3:])
        assert args.which == "run" and args.out and args.workers == 2
        assert parse_agent(args.agent)[0] in UNTRAINED
        assert load_protocol(args.protocol).split == "test"


def _episode(k: int, difficulty: str, success: bool) -> dict:
    return {"episode_id": f"h:{k:06d}", "scene_id": "h", "difficulty": difficulty,
            "success": success, "spl": 0.5 if success else 0.0, "soft_spl": 0.5,
            "distance_to_goal": 0.5, "episode_length": 10}


def _checkout(tmp_path: Path, provenance: dict | None = None) -> Path:
    """A checkout of two rows on the same 8 episodes (easy: 3 of 4 and 1 of 4 succeed)."""
    eps = tmp_path / "docs" / "episodes"
    eps.mkdir(parents=True)
    prov = {"recipe": "rl_baseline_cpu", "seed": 1, "protocol": "tiny", "commit": "a" * 40}
    for name, wins in {"a.json": {0, 1, 2, 4}, "b.json": {0}}.items():
        header = {"split": "test", "method": name}
        if provenance is not False:
            header["provenance"] = provenance or prov
        write_episodes(eps / name, header, [_episode(k, "easy" if k < 4 else "medium", k in wins)
                                            for k in range(8)])
    (eps / "registry.yaml").write_text(json.dumps({"tables": {"tiny": {
        "protocol": "tiny", "rows": [{"label": "A", "file": "a.json", "readme": True}],
        "references": [{"label": "B", "file": "b.json"}]}}}))
    (tmp_path / "docs" / "results.md").write_text(
        "# Results\n<!-- report:tiny -->\nold\n<!-- /report:tiny -->\nafter\n")
    (tmp_path / "README.md").write_text("x\n<!-- report:summary -->\n<!-- /report:summary -->\n")
    return tmp_path


def test_report_writes_wilson_intervals_and_check_catches_an_edited_number(tmp_path):
    root = _checkout(tmp_path)
    problems, written = report(root)
    assert problems == [] and sorted(written) == ["README.md", "docs/results.md"]
    text = (root / "docs" / "results.md").read_text()
    # 3 of 4: Wilson's 95 % interval is [30.1, 95.4]; 1 of 4 medium: [4.6, 69.9]
    assert "| A | `python -m memnav.recipes run rl_baseline_cpu --seed 1` | — | 75.0 [30.1, " \
           "95.4] | 37.5 | 25.0 [4.6, 69.9] | 12.5 |" in text
    assert text.endswith("<!-- /report:tiny -->\nafter\n")
    assert report(root, check=True) == ([], [])
    (root / "docs" / "results.md").write_text(text.replace("75.0 [30.1", "76.0 [30.1"))
    problems, _ = report(root, check=True)
    assert problems == ["docs/results.md: block 'tiny' differs from what `python -m "
                        "memnav.eval report` builds"]
    readme = (root / "README.md").read_text()
    (root / "README.md").write_text(readme.replace("| A |", "| A, edited |"))
    assert any(p.startswith("README.md: block 'summary'") for p in report(root, check=True)[0])


def test_a_file_without_provenance_is_refused_by_name(tmp_path):
    root = _checkout(tmp_path, provenance=False)
    with pytest.raises(ValueError, match=r"a\.json: no provenance header"):
        report(root, check=True)


def test_a_row_of_another_protocol_is_refused(tmp_path):
    root = _checkout(tmp_path, provenance={"recipe": "x", "seed": 0, "protocol": "val128",
                                           "commit": "b" * 40})
    with pytest.raises(ValueError, match=r"a\.json: protocol 'val128', but tables\.tiny"):
        build(root)


def test_a_recipe_stamped_protocol_is_read_by_its_name(tmp_path):
    """Files a recipe stamps carry the protocol as a mapping (its fields and name)."""
    root = _checkout(tmp_path, provenance={"recipe": "rl_baseline_cpu", "seed": 0,
                                           "protocol": {"name": "tiny", "split": "test"},
                                           "commit": "c" * 40})
    assert "`python -m memnav.recipes run rl_baseline_cpu --seed 0`" in build(root)["tiny"]


def test_a_file_of_an_untrained_agent_shows_its_evaluation_command(tmp_path):
    root = _checkout(tmp_path, provenance={"agent": "oracle", "protocol": "tiny",
                                           "commit": "d" * 40, "recipe": None, "seed": None})
    assert ("`python -m memnav.eval run --agent oracle --protocol tiny --workers 2 "
            "--out runs/eval/oracle` (at "
            "ddddddd)") in build(root)["tiny"]
