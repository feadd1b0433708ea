"""A stage's config from its defaults list: YAML fragments merged in order, then dotted
overrides — what ``--config A --config B --key value`` gives LightningCLI, computed here so
that the runner can hash it, write it as the stage's one ``config.yaml`` and show it.

Merging follows jsonargparse: mappings merge key by key, anything else (lists included) is
replaced, and a node whose ``class_path`` changes starts over. A dotted key walks through a
``class_path`` node's ``init_args`` as the CLI does (``model.ppo.lr`` is
``model.init_args.ppo.lr``).
"""

from __future__ import annotations

import copy
from typing import Any

from memnav.config_files import find_file, read_yaml

_CLASS_KEYS = ("class_path", "init_args", "dict_kwargs")


def merge(base: dict, update: dict) -> dict:
    """``update`` over ``base`` (neither changed)."""
    if "class_path" in update and base.get("class_path") not in (None, update["class_path"]):
        return copy.deepcopy(update)
    out = copy.deepcopy(base)
    for key, value in update.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def set_dotted(config: dict, key: str, value: Any) -> None:
    """``config[a][b]... = value`` for ``key = "a.b..."``, through ``init_args``."""
    parts = key.split(".")
    node = config
    for i, part in enumerate(parts):
        if "class_path" in node and part not in _CLASS_KEYS:
            node = node.setdefault("init_args", {})
        if i == len(parts) - 1:
            node[part] = copy.deepcopy(value)
            return
        child = node.get(part)
        if child is None:
            child = node[part] = {}
        if not isinstance(child, dict):
            raise ValueError(f"{key}: {'.'.join(parts[:i + 1])} is a value "
                             f"({child!r}), not a group of options")
        node = child


def get_dotted(config: dict, key: str, default: Any = None) -> Any:
    """``config``'s value at the dotted ``key`` (through ``init_args``), else ``default``."""
    node: Any = config
    for part in key.split("."):
        if isinstance(node, dict) and "class_path" in node and part not in _CLASS_KEYS:
            node = node.get("init_args", {})
        if not isinstance(node, dict) or part not in node:
            return default
        node = node[part]
    return node


def compose(defaults: list[str], overrides: dict[str, Any], what: str) -> dict:
    """The fragments of ``defaults`` merged in order, then ``overrides`` (dotted keys)."""
    config: dict = {}
    for fragment in defaults:
        config = merge(config, read_yaml(find_file(fragment, what), what))
    for key, value in overrides.items():
        set_dotted(config, key, value)
    return config
