"""
The one reader of users' YAML: safe, bounded, with YAML 1.2 floats.

PyYAML follows YAML 1.1, where ``9.8e9`` (no dot, no exponent sign) is a *string*; users
write it as a number, so the loader adds the YAML 1.2 float pattern.

Bounds (each violation is a :class:`YAMLLimitError`, a ``yaml.YAMLError`` with a one-line
message, so every caller that already reports malformed YAML reports these too):

* text size: at most :data:`MAX_TEXT_BYTES` (a 100,000-point meridian is about 3 MB);
* nesting depth of collections: at most :data:`MAX_DEPTH` (the deepest valid document of
  the package is 4 levels; PyYAML's recursive composer would otherwise overflow the stack);
* expanded size: the document, with every alias expanded, holds at most
  :data:`MAX_EXPANDED_NODES` nodes (an alias bomb, "billion laughs", is refused in linear
  time, before anything walks the expanded tree);
* duplicate keys in a mapping are refused (PyYAML silently keeps the last one);
* a scalar the constructor cannot convert (e.g. an integer of more than 4,300 digits, a bad
  timestamp) is reported as malformed YAML, not as a ``ValueError``.
"""
from __future__ import annotations

from pathlib import Path
import re
from typing import Any

import yaml

#: Largest YAML text accepted (bytes of UTF-8).
MAX_TEXT_BYTES = 32 * 1024 * 1024
#: Deepest nesting of mappings and sequences accepted.
MAX_DEPTH = 32
#: Largest number of nodes of the document with all aliases expanded.
MAX_EXPANDED_NODES = 2_000_000


class YAMLLimitError(yaml.YAMLError):
    """A YAML document beyond one of the bounds of this module, or not constructible."""

    def __init__(self, problem: str, mark: Any = None):
        super().__init__(problem)
        self.problem = problem
        self.problem_mark = mark

    def __str__(self) -> str:
        return self.problem


class SafeLoader12(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 floats, a nesting bound and no duplicate keys."""

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):  # noqa: D102 - PyYAML hook
        if self.check_event(yaml.SequenceStartEvent, yaml.MappingStartEvent):
            self._depth += 1
            try:
                if self._depth > MAX_DEPTH:
                    raise YAMLLimitError(f'nesting deeper than {MAX_DEPTH} levels',
                                         self.peek_event().start_mark)
                return super().compose_node(parent, index)
            finally:
                self._depth -= 1
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):  # noqa: D102 - PyYAML hook
        if isinstance(node, yaml.MappingNode):
            seen = set()
            for key_node, _ in node.value:
                if key_node.tag == 'tag:yaml.org,2002:merge':
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    dup = key in seen
                except TypeError:      # unhashable key: PyYAML reports it below
                    continue
                if dup:
                    raise YAMLLimitError(f'duplicate key {_short(key)}', key_node.start_mark)
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


SafeLoader12.add_implicit_resolver(
    'tag:yaml.org,2002:float',
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                 |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                 |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                 |[-+]?\.(?:inf|Inf|INF)
                 |\.(?:nan|NaN|NAN))$""", re.X),
    list('-+0123456789.'))


def _short(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[:limit - 3] + '...'


def _expanded_size(root) -> int:
    """Node count of the tree under ``root`` with aliases expanded (memoised, iterative)."""
    size: dict[int, int] = {}
    stack = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if key in size and not done:
            continue
        if isinstance(node, yaml.ScalarNode):
            size[key] = 1
            continue
        children = ([c for pair in node.value for c in pair]
                    if isinstance(node, yaml.MappingNode) else list(node.value))
        if done:
            total = 1 + sum(size.get(id(c), 0) for c in children)
            size[key] = total
            if total > MAX_EXPANDED_NODES:
                raise YAMLLimitError(f'more than {MAX_EXPANDED_NODES:,} values once aliases '
                                     'are expanded (alias bomb?)', node.start_mark)
            continue
        size[key] = 0          # in progress: a cycle (recursive alias) adds nothing more
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in size)
    return size[id(root)]


def describe(exc: yaml.YAMLError) -> str:
    """One line for a YAML error: `` at line N: problem`` (or ``: problem``)."""
    mark = getattr(exc, 'problem_mark', None)
    where = f' at line {mark.line + 1}: ' if mark is not None else ': '
    if isinstance(exc, yaml.reader.ReaderError):
        what = f'character #x{exc.character:04x} not allowed (position {exc.position})' \
            if isinstance(exc.character, int) else str(exc.reason)
    else:
        what = getattr(exc, 'problem', None) or str(exc)
    return where + ' '.join(str(what).split())


def safe_load(text: str) -> Any:
    """
    Parse YAML text safely (no arbitrary objects), within the bounds of this module.

    Parameters
    ----------
    text : str
        The document.

    Returns
    -------
    The constructed document (None for an empty one).

    Raises
    ------
    yaml.YAMLError
        Malformed YAML, or a :class:`YAMLLimitError` for a document beyond the bounds.

    """
    if len(text) > MAX_TEXT_BYTES:
        raise YAMLLimitError(f'{len(text):,} characters, more than the limit of '
                             f'{MAX_TEXT_BYTES:,}')
    loader = SafeLoader12(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node)
        return loader.construct_document(node)
    except yaml.YAMLError:
        raise
    except RecursionError:
        raise YAMLLimitError(f'nesting deeper than {MAX_DEPTH} levels') from None
    except (ValueError, TypeError, OverflowError) as exc:
        raise YAMLLimitError(f'value cannot be read ({_short(str(exc), 80)})') from None
    finally:
        loader.dispose()


def read_text(path: str | Path, what: str, error: type[Exception]) -> str:
    """
    Return the UTF-8 text of a user's file, or raise ``error`` with one line naming it.

    Files larger than :data:`MAX_TEXT_BYTES` are refused before they are read.
    """
    p = Path(path)
    try:
        size = p.stat().st_size
        if size > MAX_TEXT_BYTES:
            raise error(f'{p}: {what} file is {size:,} bytes, more than the limit of '
                        f'{MAX_TEXT_BYTES:,}')
        return p.read_text(encoding='utf-8')
    except FileNotFoundError:
        raise error(f'{p}: no such {what} file') from None
    except IsADirectoryError:
        raise error(f'{p}: is a directory, expected a {what} file') from None
    except UnicodeDecodeError as exc:
        raise error(f'{p}: cannot read {what} file: not UTF-8 text (byte {exc.start})') from None
    except OSError as exc:
        raise error(f'{p}: cannot read {what} file: {exc.strerror or exc}') from None
