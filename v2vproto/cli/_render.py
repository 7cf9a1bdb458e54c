"""Rendering decoded values for people: a rich tree of the JER form."""

from __future__ import annotations

from typing import Any

from rich.markup import escape
from rich.text import Text
from rich.tree import Tree

__all__ = ["value_tree"]


def _label(key: str, value: Any) -> str:
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif value is None:
        text = "null"
    elif isinstance(value, (int, float)):
        text = str(value)
    else:
        text = escape(repr(value) if isinstance(value, str) else str(value))
    return f"[bold]{escape(key)}[/]: {text}"


def _leaf(markup: str) -> Text:
    # on a terminal a long value (a signature in hex) folds onto the next
    # line rather than being cropped at the edge
    text = Text.from_markup(markup, overflow="fold")
    text.no_wrap = False  # the console soft-wraps, which would crop a tree line
    return text


def _add(node: Tree, key: str, value: Any) -> None:
    if isinstance(value, dict):
        child = node.add(f"[bold]{escape(key)}[/]")
        for k, v in value.items():
            _add(child, k, v)
    elif isinstance(value, list):
        child = node.add(f"[bold]{escape(key)}[/] [dim]({len(value)} item{'s' if len(value) != 1 else ''})[/]")
        for i, v in enumerate(value):
            _add(child, f"[{i}]", v)
    else:
        node.add(_leaf(_label(key, value)))


def value_tree(title: str, value: Any) -> Tree:
    """A tree whose root is ``title`` and whose branches are ``value``'s fields."""
    tree = Tree(title)
    if isinstance(value, dict):
        for k, v in value.items():
            _add(tree, k, v)
    else:
        _add(tree, "value", value)
    return tree
