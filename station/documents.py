"""JSON and YAML documents read with bounds: what a scenario, a body or a sweep spec may be.

A document is data a person writes: mappings, lists, strings and numbers a few levels deep.
So the readers refuse what only an attack needs, before anything is built from it:

- YAML aliases (`*name`): a few kilobytes of nested aliases expand to gigabytes (a 2.6 KB
  body became 160,000 obstacles); anchors without aliases are harmless and stay allowed;
- nesting deeper than `MAX_DEPTH` (deep nesting made the parsers recurse until RecursionError);
- integers beyond `MAX_INT` (a 5000-digit integer made int() raise ValueError).

Whether a float is finite is the schema's to judge (it names the field).

Every refusal is a `DocumentError` with one line saying why; nothing else escapes.
"""

from __future__ import annotations

import json
from typing import Any

import yaml

MAX_DEPTH = 32  # a scenario is at most about 6 levels deep
MAX_INT = 2**53  # integers a float can hold exactly: every number the schemas take


class DocumentError(ValueError):
    """The text is not an acceptable document; the message says why (with a line when known)."""


class _NoAliasLoader(yaml.SafeLoader):
    """PyYAML's safe loader, refusing aliases and nesting beyond MAX_DEPTH as it composes."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._depth = 0

    def fetch_flow_collection_start(self, token_class: Any) -> None:
        """`[` or `{`: refused beyond MAX_DEPTH as the scanner reads it (its look-ahead over open
        flow levels grows with their number: 100,000 of them took a quarter second)."""
        if self.flow_level >= MAX_DEPTH:
            raise DocumentError(f"nested deeper than {MAX_DEPTH} levels (line {self.line + 1})")
        super().fetch_flow_collection_start(token_class)

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            mark = self.peek_event().start_mark
            raise DocumentError(f"YAML aliases are not accepted (line {mark.line + 1})")
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                mark = self.peek_event().start_mark
                raise DocumentError(f"nested deeper than {MAX_DEPTH} levels (line {mark.line + 1})")
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def load_json(text: str) -> Any:
    """A JSON document within the bounds (DocumentError otherwise)."""
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DocumentError(f"not valid JSON at line {exc.lineno}: {exc.msg}") from None
    except RecursionError:
        raise DocumentError(f"nested deeper than {MAX_DEPTH} levels") from None
    except ValueError as exc:  # int() beyond Python's digit limit
        raise DocumentError(f"a number is too large: integers up to 2^53 ({exc})") from None
    _check(data)
    return data


def load_yaml(text: str) -> Any:
    """A YAML document (JSON is YAML too) within the bounds (DocumentError otherwise)."""
    loader = _NoAliasLoader(text)
    try:
        data = loader.get_single_data()
    except DocumentError:
        raise
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or type(exc).__name__
        raise DocumentError(f"not valid YAML{line}: {problem}") from None
    except RecursionError:
        raise DocumentError(f"nested deeper than {MAX_DEPTH} levels") from None
    except ValueError as exc:  # the int constructor beyond Python's digit limit
        raise DocumentError(f"a number is too large: integers up to 2^53 ({exc})") from None
    finally:
        loader.dispose()
    _check(data)
    return data


def _check(data: Any) -> None:
    """Depth and integer size, without recursion."""
    todo: list[tuple[Any, int]] = [(data, 1)]
    while todo:
        value, depth = todo.pop()
        if depth > MAX_DEPTH:
            raise DocumentError(f"nested deeper than {MAX_DEPTH} levels")
        if isinstance(value, dict):
            todo += [(k, depth + 1) for k in value]
            todo += [(v, depth + 1) for v in value.values()]
        elif isinstance(value, list):
            todo += [(v, depth + 1) for v in value]
        elif isinstance(value, bool):
            continue
        elif isinstance(value, int) and abs(value) > MAX_INT:
            raise DocumentError("a number is too large: integers up to 2^53")
