"""Reading a YAML configuration file with limits, so that no file can hang, exhaust or crash
the reader.

- the path must be a regular file (a FIFO, a directory or a device is refused before any read,
  so nothing blocks) of at most `MAX_BYTES`, in UTF-8;
- nesting deeper than `MAX_DEPTH` is refused while composing (PyYAML recurses per level);
- aliases are allowed, but the document they expand to must stay below `MAX_NODES` nodes and
  must not contain itself (a 1.6 KB "billion laughs" file is a one-line error);
- a key given twice in one mapping is an error (PyYAML keeps the last one silently);
- numbers in exponent form without a dot (`1e-3`, `5E6`) are numbers, as in YAML 1.2 (PyYAML
  reads them as strings); dates stay strings.

Every problem is a `ConfigError(file, key, ...)`; the key path is given where one applies.
"""

from __future__ import annotations

import os
import re
import stat
from pathlib import Path
from typing import Any

import yaml
from yaml.nodes import MappingNode, ScalarNode, SequenceNode

from .errors import ConfigError

MAX_BYTES = 1 << 20          # 1 MiB: the largest shipped file is under 4 KB
MAX_DEPTH = 40               # mappings and lists inside each other
MAX_NODES = 200_000          # after alias expansion

_MERGE = "tag:yaml.org,2002:merge"
_FLOAT_12 = re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$")


class _TooDeep(Exception):
    def __init__(self, mark, path: str):
        self.mark, self.path = mark, path


class _Loader(yaml.SafeLoader):
    """SafeLoader with a depth limit, YAML 1.2 exponent floats and no implicit timestamps."""

    def __init__(self, stream):
        super().__init__(stream)
        self._path: list = []           # where the composer is: mapping keys and list indices

    def compose_node(self, parent, index):
        self._path.append(index.value if isinstance(index, ScalarNode) else index)
        try:
            if len(self._path) > MAX_DEPTH:
                raise _TooDeep(self.peek_event().start_mark, _path_text(self._path))
            return super().compose_node(parent, index)
        finally:
            self._path.pop()


def _path_text(parts: list, shown: int = 6) -> str:
    out = ""
    for p in [p for p in parts if p is not None][:shown]:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out + "..."


_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:timestamp"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_Loader.add_implicit_resolver("tag:yaml.org,2002:float", _FLOAT_12, list("-+0123456789."))


def read_bytes(path: Path, limit: int = MAX_BYTES) -> bytes:
    """The bytes of a regular file of at most `limit` bytes; never blocks on a FIFO."""
    name = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except OSError as exc:
        raise ConfigError(name, "", f"cannot be read ({exc.strerror})") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            kind = ("a directory" if stat.S_ISDIR(st.st_mode) else "a FIFO" if stat.S_ISFIFO(st.st_mode)
                    else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode) else "a socket")
            raise ConfigError(name, "", f"is not a regular file (it is {kind})")
        if st.st_size > limit:
            raise ConfigError(name, "", f"is larger than {limit // 1024} KiB ({st.st_size} bytes)")
        chunks, size = [], 0
        while size <= limit:
            chunk = os.read(fd, 65536)
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
        if size > limit:
            raise ConfigError(name, "", f"is larger than {limit // 1024} KiB")
        return b"".join(chunks)
    except OSError as exc:
        raise ConfigError(name, "", f"cannot be read ({exc.strerror})") from None
    finally:
        os.close(fd)


def read_text(path: Path) -> str:
    """A regular file's UTF-8 text (a leading byte-order mark is dropped)."""
    data = read_bytes(path)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise ConfigError(str(path), "", f"is not UTF-8 text (byte 0x{data[exc.start]:02x} on line {line})") from None
    return text[1:] if text.startswith("\ufeff") else text


def read_yaml(path) -> Any:
    """The document of a YAML file, checked as described in the module docstring."""
    return parse_yaml(read_text(Path(path)), str(path))


def parse_yaml(text: str, file: str) -> Any:
    loader = None
    try:
        loader = _Loader(text)              # its reader already refuses control characters
        node = loader.get_single_node()
        if node is None:
            return None
        _check_tree(node, file)
        return loader.construct_document(node)
    except ConfigError:
        raise
    except _TooDeep as exc:
        raise ConfigError(file, exc.path, f"nests lists and mappings deeper than {MAX_DEPTH} levels"
                                          f" (line {exc.mark.line + 1})") from None
    except yaml.reader.ReaderError as exc:
        line = text[:exc.position].count("\n") + 1
        char = exc.character if isinstance(exc.character, int) else ord(exc.character)
        raise ConfigError(file, "", f"is not valid YAML: control character #x{char:02x} on line {line}") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(file, "", f"is not valid YAML{where}: {problem}") from None
    except (ValueError, OverflowError, TypeError) as exc:     # a constructor refusing a scalar
        raise ConfigError(file, "", f"is not valid YAML: {exc}") from None
    finally:
        if loader is not None:
            loader.dispose()


def _check_tree(root, file: str) -> None:
    """Duplicate keys (with their path), recursive aliases and the expanded size."""
    sizes: dict[int, int] = {}
    active: set[int] = set()

    def size(node, path: str) -> int:
        key = id(node)
        if key in sizes:
            return sizes[key]
        if key in active:
            raise ConfigError(file, path, f"an alias refers to a node that contains it (line {node.start_mark.line + 1})")
        active.add(key)
        total = 1
        if isinstance(node, SequenceNode):
            for i, child in enumerate(node.value):
                total += size(child, f"{path}[{i}]")
        elif isinstance(node, MappingNode):
            seen: dict[str, int] = {}
            for k, v in node.value:
                if isinstance(k, ScalarNode):
                    name = k.value
                    if k.tag != _MERGE:
                        if name in seen:
                            raise ConfigError(file, _join(path, name),
                                              f"duplicate key (lines {seen[name]} and {k.start_mark.line + 1})")
                        seen[name] = k.start_mark.line + 1
                else:
                    name = "?"
                    total += size(k, path)
                total += size(v, _join(path, name))
        active.discard(key)
        if total > MAX_NODES:
            raise ConfigError(file, path, f"expands to more than {MAX_NODES} values (aliases: line {node.start_mark.line + 1})")
        sizes[key] = total
        return total

    size(root, "")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key
