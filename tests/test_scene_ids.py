"""Scene ids (forms, splits, loading) and the import layering of ``memnav.envs``."""

import ast
from pathlib import Path

import pytest

from memnav.envs.layout import generate_house
from memnav.envs.scene_ids import (SceneSplits, is_procedural, load_model, load_scene,
                                   procedural_scene_id)

ROOT = Path(__file__).parents[1]


def test_scene_splits_are_disjoint_and_scene_ids_resolve(tmp_path):
    s = SceneSplits()
    train, val, test = (set(s.seeds(k)) for k in ("train", "val", "test"))
    assert (len(train), len(val), len(test)) == (72, 14, 14)
    assert not (train & val or train & test or val & test)
    assert s.scene_ids("val")[:2] == ["house_100000", "house_100001"]
    assert procedural_scene_id(3) == "house_000003" and is_procedural("house_000003")
    assert not is_procedural(str(tmp_path / "house_000003.json"))
    assert load_scene("house_000003") == generate_house(3)
    generate_house(4).to_json(tmp_path / "mine.json")
    assert load_scene(str(tmp_path / "mine.json")) == generate_house(4)
    with pytest.raises(ValueError, match="unknown scene id 'gibson/Adrian'"):
        load_scene("gibson/Adrian")
    with pytest.raises(ValueError, match="unknown scene id 'gibson/Adrian'"):
        load_model("gibson/Adrian")


def test_a_house_id_loads_with_its_house_spec(tmp_path):
    loaded = load_model("house_000002")
    assert loaded.spec == generate_house(2) and loaded.source == "house_000002"
    assert loaded.model.ngeom > 0 and not loaded.floor_support


# ----------------------------------------------------------------------------- layering


def _imported_names(source: str, module: str, is_package: bool) -> set[str]:
    """Dotted names ``module`` imports anywhere (module level and inside functions), relative
    imports resolved; ``from a import b`` gives ``a.b`` (a submodule or a name in ``a``)."""
    package = module if is_package else module.rpartition(".")[0]
    names = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            parts = package.split(".")
            base = ".".join(parts[:len(parts) - node.level + 1] + [node.module or ""]) \
                if node.level else node.module
            names |= {f"{base.rstrip('.')}.{a.name}" for a in node.names}
    return names


def _import_graph(root: Path, package: str = "memnav.envs") -> dict[str, set[str]]:
    """Module -> the modules of ``package`` it imports. Importing ``a.b.c`` also runs the
    packages above it (``a.b``), except those the importer sits in."""
    files = {}
    for path in (root / package.replace(".", "/")).rglob("*.py"):
        parts = list(path.relative_to(root).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        files[".".join(parts[:-1] if is_package else parts)] = (path, is_package)

    def known(name: str) -> str | None:  # the longest module prefix of a dotted name
        while name and name not in files:
            name = name.rpartition(".")[0]
        return name or None

    graph = {}
    for module, (path, is_package) in files.items():
        inside = {module.rsplit(".", k)[0] for k in range(1, module.count(".") + 1)}
        graph[module] = set()
        for name in _imported_names(path.read_text(), module, is_package):
            target = known(name)
            if target is None or target == module:
                continue
            graph[module].add(target)
            above = {target.rsplit(".", k)[0] for k in range(1, target.count(".") + 1)}
            graph[module] |= {p for p in above if p in files} - inside - {module}
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of ``graph`` (first module repeated at the end), or None."""
    state: dict[str, str] = {}

    def visit(path: list[str]) -> list[str] | None:
        state[path[-1]] = "open"
        for dep in sorted(graph[path[-1]]):
            if state.get(dep) == "open":
                return path[path.index(dep):] + [dep]
            if dep not in state and (found := visit(path + [dep])):
                return found
        state[path[-1]] = "done"
        return None

    for module in sorted(graph):
        if module not in state and (found := visit([module])):
            return found
    return None


def test_the_cycle_finder_sees_function_level_and_package_imports():
    src = "import os\nfrom memnav.envs.house import HouseSpec\n\n\ndef f():\n" \
          "    from .assets.sources import resolve_scenes\n    from . import gl\n"
    assert _imported_names(src, "memnav.envs.scene", False) == {
        "os", "memnav.envs.house.HouseSpec", "memnav.envs.assets.sources.resolve_scenes",
        "memnav.envs.gl"}
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None
    graph = _import_graph(ROOT)
    assert "memnav.envs.scene_ids" in graph["memnav.envs.scene"]
    # builder imports assets.furniture_meshes, which runs the assets package first
    assert {"memnav.envs.assets", "memnav.envs.assets.furniture_meshes"} <= \
        graph["memnav.envs.builder"]


def test_envs_modules_import_each_other_without_cycles():
    """Each layer imports only those below it, at module level or inside a function: scene
    ids -> files and houses, not back (no import inside a function to dodge a cycle)."""
    cycle = _cycle(_import_graph(ROOT))
    assert cycle is None, "import cycle in memnav.envs: " + " -> ".join(cycle)


def test_packages_are_layered_envs_models_eval_lit():
    """Data flows envs -> models -> eval -> lit: no package imports one above it (evaluation
    loads checkpoints through ``MemoryAgent``, not the Lightning module), and no module of
    memnav sits in an import cycle."""
    graph = _import_graph(ROOT, "memnav")
    layer = {"envs": 0, "models": 1, "eval": 2, "lit": 3}
    package = lambda m: m.split(".")[1] if m.count(".") else ""  # noqa: E731
    upward = sorted(f"{a} -> {b}" for a, deps in graph.items() for b in deps
                    if package(a) in layer and package(b) in layer
                    and layer[package(b)] > layer[package(a)])
    assert not upward, upward
    cycle = _cycle(graph)
    assert cycle is None, "import cycle in memnav: " + " -> ".join(cycle)
