"""The results tables, built from the kept episodes files: ``python -m memnav.eval report``.

``docs/episodes/registry.yaml`` names the rows: per table an evaluation protocol, its
policies' episodes files, the reference methods on the same episodes (SPTM, the blind
walker, the oracle) and the paper's figures as other data. Each file's ``provenance``
header says what made it; the report turns that into the command that reproduces the row.
The tables go between markers in the docs (``<!-- report:NAME -->`` … ``<!-- /report:NAME
-->``); ``--check`` rebuilds them and fails where a committed doc differs, where a file has
no provenance, or where a row's file is not on the table's protocol.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from memnav.atomic import write_bytes_atomic
from memnav.eval.metrics import Estimate, aggregate

GROUPS = ("easy", "medium", "hard", "extra", "overall")
REGISTRY = "docs/episodes/registry.yaml"
DOCS = {"results": "docs/results.md", "readme": "README.md"}
"""Each block's document: ``results`` holds the full tables, ``readme`` the short one."""
UNTRAINED = ("oracle", "forward", "random", "blind")
"""Agents a file's own ``memnav.eval run`` command reproduces without a trained network."""


@dataclass(frozen=True)
class Row:
    """One line of a table: a label, the episodes file and what the registry adds."""

    label: str
    path: Path
    header: dict
    episodes: list[dict]
    wall: str = ""
    readme: bool = False

    @property
    def provenance(self) -> dict:
        return self.header.get("provenance") or {}


def _fail(where: str, why: str) -> ValueError:
    return ValueError(f"{where}: {why}")


def load_row(entry: dict, root: Path, where: str) -> Row:
    """A registry entry (``label``, ``file``, optional ``wall``, ``readme``) read with its
    episodes file; a file without provenance (or not an episodes file) is refused."""
    for key in ("label", "file"):
        if not isinstance(entry, dict) or not isinstance(entry.get(key), str):
            raise _fail(where, f"expected a mapping with a string {key!r}, got {entry!r}")
    path = root / "docs" / "episodes" / entry["file"]
    try:
        data = json.loads(path.read_text())
        episodes = data["episodes"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        raise _fail(str(path), f"not an episodes file memnav wrote ({e})") from e
    prov = data.get("provenance")
    if not isinstance(prov, dict) or not prov.get("commit") or not protocol_name(prov):
        raise _fail(str(path), "no provenance header (commit and protocol): the report shows "
                               "only results that say what made them")
    header = {k: v for k, v in data.items() if k != "episodes"}
    return Row(entry["label"], path, header, episodes, str(entry.get("wall", "")),
               bool(entry.get("readme", False)))


def protocol_name(prov: dict) -> str | None:
    """The protocol a file ran: a name, or (files a recipe stamped) a mapping with one."""
    p = prov.get("protocol")
    return p.get("name") if isinstance(p, dict) else p


def command_args(prov: dict) -> list[str] | None:
    """The ``python -m memnav.recipes`` arguments that reproduce a file, from its provenance
    (a stage shared by every seed, e.g. the baselines: seed 0's run makes it); None where
    no current recipe does."""
    recipe, seed = prov.get("recipe"), prov.get("seed")
    return ["run", recipe, "--seed", str(seed if seed is not None else 0)] if recipe else None


def command(prov: dict) -> str:
    """The command cell of a row: the recipe that makes the file, else the evaluation that
    made it (an agent needing no trained network, on the table's protocol), else its
    commit."""
    args = command_args(prov)
    agent = str(prov.get("agent") or "")
    if args is None and agent in UNTRAINED and prov.get("commit"):
        return (f"`python -m memnav.eval run --agent {agent} --protocol {protocol_name(prov)} "
                f"--workers 2 --out runs/eval/{agent}` (at {str(prov['commit'])[:7]})")
    if args is None:
        return f"commit {str(prov.get('commit'))[:7]} (no current recipe)"
    stage = prov.get("stage")
    shared = f" (its {stage} stage)" if prov.get("seed") is None and stage else ""
    return f"`python -m memnav.recipes {' '.join(args)}`{shared}"


def _cell(e: Estimate, interval: bool = True) -> str:
    if math.isnan(e.mean):
        return "–"
    if not interval or math.isnan(e.low):
        return f"{100 * e.mean:.1f}"
    return f"{100 * e.mean:.1f} [{100 * e.low:.1f}, {100 * e.high:.1f}]"


def _cells(row: Row) -> list[str]:
    table = aggregate(row.episodes)
    out = []
    for g in GROUPS:
        if g in table:
            out += [_cell(table[g]["success"]), _cell(table[g]["spl"], interval=False)]
        else:
            out += ["–", "–"]
    return out


def _check_same_episodes(rows: list[Row], protocol: str, where: str) -> None:
    """Every row of a table ran the table's protocol, on the same episode ids."""
    ids = None
    for r in rows:
        if protocol_name(r.provenance) != protocol:
            raise _fail(str(r.path), f"protocol {protocol_name(r.provenance)!r}, but {where} "
                                     f"is a table of protocol {protocol!r}")
        mine = sorted(e["episode_id"] for e in r.episodes)
        if ids is None:
            ids, first = mine, r.path
        elif mine != ids:
            raise _fail(str(r.path), f"not the episodes of {first.name} ({len(mine)} against "
                                     f"{len(ids)}; {where} pairs rows episode by episode)")


def full_table(name: str, spec: dict, rows: list[Row], refs: list[Row]) -> str:
    """The full table of one protocol: policies, references, the paper's figures."""
    head = ["Method", "reproduce", "policy wall time"] + [
        f"{g} {m}" for g in GROUPS for m in ("Succ.", "SPL")]
    lines = [f"{spec.get('title', name)} (`{name}`; success in % with Wilson 95 % "
             "intervals, SPL × 100):", "",
             "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows + refs:
        lines.append("| " + " | ".join([r.label, command(r.provenance), r.wall or "—"]
                                       + _cells(r)) + " |")
    commits = sorted({(str(r.provenance.get("commit"))[:7], r.path.name) for r in rows + refs
                      if r.provenance.get("reconstructed")})
    if commits:
        lines += ["", "Provenance reconstructed after the fact (the recipe that reproduces the "
                      "row; the file came from the commit given): " +
                  "; ".join(f"`{f}` {c}" for c, f in commits) + "."]
    paper = spec.get("paper")
    if paper:
        lines += ["", f"Other data, not comparable: {paper['source']}", "",
                  "| Method | " + " | ".join(f"{g} Succ. | {g} SPL" for g in paper["groups"])
                  + " |", "|" + "---|" * (1 + 2 * len(paper["groups"]))]
        for method, values in paper["rows"].items():
            cells = [f"{v:.2f}" for g in paper["groups"] for v in values[g]]
            lines.append("| " + " | ".join([method] + cells) + " |")
    return "\n".join(lines)


def short_table(tables: dict[str, tuple[dict, list[Row], list[Row]]]) -> str:
    """The README's table: the rows marked ``readme`` and the references, overall and hard."""
    head = ["Method (test split, 400 episodes)", "overall Succ.", "overall SPL", "hard Succ.",
            "reproduce"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for name, (spec, rows, refs) in tables.items():
        for r in [r for r in rows if r.readme] + [r for r in refs if r.readme]:
            t = aggregate(r.episodes)
            hard = t.get("hard", {}).get("success")
            lines.append("| " + " | ".join([
                r.label, _cell(t["overall"]["success"]),
                _cell(t["overall"]["spl"], interval=False),
                _cell(hard) if hard else "–", command(r.provenance)]) + " |")
    return "\n".join(lines)


def build(root: Path) -> dict[str, str]:
    """``{block name: markdown}`` from the registry under ``root``."""
    reg_path = root / REGISTRY
    try:
        registry = yaml.safe_load(reg_path.read_text())
    except (OSError, yaml.YAMLError) as e:
        raise _fail(str(reg_path), f"cannot read the registry ({e})") from e
    if not isinstance(registry, dict) or not isinstance(registry.get("tables"), dict):
        raise _fail(str(reg_path), "expected a mapping 'tables: {NAME: {protocol, rows, ...}}'")
    tables = {}
    for name, spec in registry["tables"].items():
        where = f"{reg_path}: tables.{name}"
        rows = [load_row(e, root, f"{where}.rows[{k}]") for k, e in
                enumerate(spec.get("rows") or [])]
        refs = [load_row(e, root, f"{where}.references[{k}]") for k, e in
                enumerate(spec.get("references") or [])]
        if not rows:
            raise _fail(where, "no rows")
        _check_same_episodes(rows + refs, spec.get("protocol"), f"tables.{name}")
        tables[name] = (spec, rows, refs)
    blocks = {name: full_table(name, *t) + "\n" for name, t in tables.items()}
    blocks["summary"] = short_table(tables) + "\n"
    return blocks


BLOCK = re.compile(r"(<!-- report:(?P<name>[\w-]+) -->\n)(?P<body>.*?)(<!-- /report:(?P=name) -->)",
                   re.S)
"""A block: its start marker's line, the body (whole lines), its end marker."""


def placed(text: str) -> dict[str, str]:
    """The report blocks of a document: ``{name: body}``."""
    return {m["name"]: m["body"] for m in BLOCK.finditer(text)}


def place(text: str, blocks: dict[str, str]) -> str:
    """``text`` with each of its report blocks replaced by the built one."""
    return BLOCK.sub(lambda m: m[1] + blocks.get(m["name"], m["body"]) + m[4], text)


def report(root: Path, check: bool = False) -> tuple[list[str], list[str]]:
    """Writes the built blocks into the docs (with ``check``: writes nothing, lists where
    they differ). Returns (problems, files written)."""
    blocks = build(root)
    problems, written, seen = [], [], set()
    for doc in DOCS.values():
        path = root / doc
        text = path.read_text()
        have = placed(text)
        seen |= set(have)
        unknown = sorted(set(have) - set(blocks))
        if unknown:
            problems.append(f"{doc}: report blocks {unknown} that the registry does not build")
        if check:
            problems += [f"{doc}: block {n!r} differs from what `python -m memnav.eval report` "
                         "builds" for n in have if n in blocks and have[n] != blocks[n]]
        elif have:
            new = place(text, blocks)
            if new != text:
                write_bytes_atomic(path, new.encode())
                written.append(doc)
    missing = sorted(set(blocks) - seen)
    if missing:
        problems.append(f"blocks {missing} appear in no doc ({', '.join(DOCS.values())})")
    return problems, written
