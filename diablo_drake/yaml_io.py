"""Typed YAML loading with one-line errors (Drake's loader raises several kinds).

Every YAML text the package reads from a user (scenario files, ``--params``, ``--set``
values) goes through :func:`load_yaml_text`, which refuses, with one :class:`ConfigError`
line, what would hurt before anything is built from it: files over
:data:`MAX_YAML_BYTES`, nesting deeper than :data:`MAX_YAML_DEPTH` and aliases that expand
to more than :data:`MAX_ALIAS_NODES` nodes ("billion laughs"). Messages quote a value
through :func:`short`, at most :data:`MAX_QUOTE` characters.

**One dialect: YAML 1.2's core schema, strict.** A plain scalar is ``null`` (``~``,
``null``, empty), a bool (``true``/``false``, also capitalised or upper case), an integer
(``17``, ``-3``, ``0o17``, ``0x1F``), a float (``1.5``, ``1e-3``, ``-2.5E+3``, ``.inf``,
``.nan``) or else a string. So ``1e-3`` is a number, while YAML 1.1's forms are text:
``yes``/``no``/``on``/``off``, sexagesimals (``1:00``), ``1_000``, ``0b101`` and dates.
An integer written with a leading zero (``017``, octal 15 in YAML 1.1, decimal 17 in 1.2)
is text too: the two dialects read it differently, so neither reading is silently taken
(a number field then says it expected a number; write ``17`` or ``0o17``). Integers are
64-bit: beyond +-(2**63 - 1) (:data:`MAX_YAML_INT`) is an error (write a float, ``1e30``).
Explicit tags are the core schema's only (``!!str``, ``!!int``, ``!!float``, ``!!bool``,
``!!null``, ``!!seq``, ``!!map``), and a value that does not read as its tag
(``!!int abc``, ``!!bool maybe``) is an error naming the field; any other tag
(``!!timestamp``, ``!!binary``, ``!!python/...``) is refused, naming the field. A key given
twice in one mapping is an error (not "the last wins"), and there are no merge keys
(``<<`` is a plain key). Only regular files are read (a FIFO or a device would block or
never end), and their size is checked before reading.
"""

import functools
import os
import re
import reprlib
import stat
from pathlib import Path

from diablo_drake.errors import InputError


class ConfigError(InputError):
    """A configuration file or value is invalid; the message names the file and field."""


MAX_YAML_BYTES = 1_000_000  # 1 MB: about 30 000 command breakpoints
MAX_YAML_DEPTH = 64  # nesting levels (the config tree has 5)
MAX_ALIAS_NODES = 10_000  # nodes all the aliases of a document may add by expansion
MAX_QUOTE = 80  # characters of a value an error message quotes
MAX_YAML_INT = 2**63 - 1  # the largest integer a YAML input may write

_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 10, 10, 6
_REPR.maxstring, _REPR.maxlong, _REPR.maxother = MAX_QUOTE, MAX_QUOTE, MAX_QUOTE
_REPR.maxset = _REPR.maxfrozenset = _REPR.maxdeque = _REPR.maxarray = 10


def short(value, limit: int = MAX_QUOTE) -> str:
    """``repr(value)``, at most ``limit`` characters (cut with ``...``), on one line; cheap
    for any size of value (it never builds the whole repr)."""
    try:
        text = _REPR.repr(value)
    except Exception:  # a repr that fails: say what it is
        text = f"<{type(value).__name__}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def clip(text, limit: int = 300) -> str:
    """A message from elsewhere (a parser, Drake) on one line, at most ``limit`` chars."""
    text = " ".join(str(text).split())
    return text if len(text) <= limit else text[:limit - 3] + "..."


def file_kind(mode: int) -> str:
    """What a ``st_mode`` is, in words (for "not a regular file" messages)."""
    for test, kind in ((stat.S_ISDIR, "a folder"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return kind
    return "not a regular file"


def open_regular(path: str | Path, limit: int, what: str = "the limit"):
    """``path`` opened for reading in binary, if it is a regular file of at most ``limit``
    bytes; else ConfigError naming it. Opened without blocking (a FIFO's open waits for a
    writer), then checked on the open file itself (no race with a file swapped in)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the file ({err.strerror or err})") from None
    info = os.fstat(fd)
    if not stat.S_ISREG(info.st_mode):
        os.close(fd)
        raise ConfigError(f"{path}: is {file_kind(info.st_mode)}, not a regular file")
    if info.st_size > limit:
        os.close(fd)
        raise ConfigError(f"{path}: the file is larger than {limit // 1000} kB, {what}")
    return os.fdopen(fd, "rb")


def read_yaml_text(path: str | Path) -> str:
    """The text of a YAML file: a regular file of at most :data:`MAX_YAML_BYTES`, UTF-8,
    else ConfigError."""
    path = Path(path)
    with open_regular(path, MAX_YAML_BYTES, "the limit of a YAML input") as f:
        try:
            raw = f.read(MAX_YAML_BYTES + 1)
        except OSError as err:
            raise ConfigError(f"{path}: cannot read the file ({err.strerror or err})") \
                from None
    if len(raw) > MAX_YAML_BYTES:  # grew since the check
        raise ConfigError(f"{path}: the file is larger than {MAX_YAML_BYTES // 1000} kB, "
                          "the limit of a YAML input")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset "
                          f"{err.start}); save the file as UTF-8") from None


def _loader():
    """The event parser (libyaml's if there): only events, no resolving or constructing."""
    import yaml

    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


# --------------------------------------------------------------------------------------------
# The dialect: YAML 1.2's core schema, strict (the module docstring)
# --------------------------------------------------------------------------------------------
_CORE = "tag:yaml.org,2002:"
_INT = re.compile(r"[-+]?(?:0|[1-9][0-9]*)|0o[0-7]+|0x[0-9a-fA-F]+")
_FLOAT = re.compile(r"[-+]?(?:[0-9]+\.[0-9]*(?:[eE][-+]?[0-9]+)?|\.[0-9]+(?:[eE][-+]?[0-9]+)?"
                    r"|[0-9]+[eE][-+]?[0-9]+)")
_SPECIAL = {f"{sign}.{inf}": float(f"{sign or '+'}inf") for sign in ("", "+", "-")
            for inf in ("inf", "Inf", "INF")}
_SPECIAL.update({f".{nan}": float("nan") for nan in ("nan", "NaN", "NAN")})
_BOOLS = {"true": True, "True": True, "TRUE": True, "false": False, "False": False,
          "FALSE": False}
_NULLS = ("", "~", "null", "Null", "NULL")


class _RefusedError(Exception):
    """A node the dialect refuses (load_yaml_text names its field)."""

    def __init__(self, node, message: str):
        super().__init__(message)
        self.node, self.message = node, message


def _tag(node) -> str:
    return "!!" + node.tag[len(_CORE):] if node.tag.startswith(_CORE) else node.tag


def _integer(text: str, node) -> int:
    body = text.lstrip("+-")
    if not _INT.fullmatch(text):
        why = ("a leading zero is octal in YAML 1.1 and decimal in 1.2: write it without, or "
               "with 0o for octal" if body[:1] == "0" and body[1:].isdigit() else "not an integer")
        raise _RefusedError(node, f"{_tag(node)}: {why}")
    base = 16 if body.startswith("0x") else 8 if body.startswith("0o") else 10
    digits = body[2:] if base != 10 else body
    # the length first: int() of thousands of digits is slow (and refused past 4300)
    if len(digits) > 22 or abs(value := int(text.replace("0o", "").replace("0x", ""),
                                                base)) > MAX_YAML_INT:
        raise _RefusedError(node, f"an integer beyond +-{MAX_YAML_INT} (64 bits); write a "
                                  "float (1e30) for a larger number")
    return value


def _plain_tag(value: str) -> str:
    """The core schema's tag of a plain scalar."""
    if value[:1] not in _FIRST:
        return _CORE + "str"
    if value in _NULLS:
        return _CORE + "null"
    if value in _BOOLS:
        return _CORE + "bool"
    if _INT.fullmatch(value):
        return _CORE + "int"
    if value in _SPECIAL or _FLOAT.fullmatch(value):
        return _CORE + "float"
    return _CORE + "str"


_FIRST = set("-+.0123456789~nNtTfF") | {""}


def _scalar(node):
    """A scalar node's value as its tag says (the implicit one or an explicit one)."""
    tag, text = node.tag, node.value
    if tag == _CORE + "str":
        return text
    if tag == _CORE + "float":
        if text in _SPECIAL:
            return _SPECIAL[text]
        if _FLOAT.fullmatch(text) or _INT.fullmatch(text) and text.lstrip("+-")[:2] \
                not in ("0x", "0o"):
            return float(text)
        raise _RefusedError(node, "!!float: not a number")
    if tag == _CORE + "int":
        return _integer(text, node)
    if tag == _CORE + "bool":
        if text not in _BOOLS:
            raise _RefusedError(node, "!!bool: not true or false")
        return _BOOLS[text]
    if tag == _CORE + "null":
        if text not in _NULLS:
            raise _RefusedError(node, "!!null: not null (~, null or nothing)")
        return None
    raise _undefined(node)


def _undefined(node) -> "_RefusedError":
    return _RefusedError(node, f"the tag {_tag(node)} is not in this dialect (YAML 1.2 core: "
                               "!!str, !!int, !!float, !!bool, !!null, !!seq, !!map)")


def _construct(root):
    """The Python data of a composed node tree: scalars by :func:`_scalar`, lists, dicts
    (a key given twice refused); an anchored node is built once and shared by its aliases."""
    from yaml.nodes import ScalarNode, SequenceNode

    built: dict = {}  # id(node) -> value, for the nodes aliases share
    building: set = set()

    def build(node):
        if isinstance(node, ScalarNode):
            return _scalar(node)
        key = id(node)
        if key in built:
            return built[key]
        if key in building:
            raise _RefusedError(node, "an alias (*name) inside the collection it names")
        building.add(key)
        if isinstance(node, SequenceNode):
            if node.tag != _CORE + "seq":
                raise _undefined(node)
            out = [build(child) for child in node.value]
        elif node.tag != _CORE + "map":
            raise _undefined(node)
        else:
            out, lines = {}, {}
            for key_node, value_node in node.value:
                if not isinstance(key_node, ScalarNode):
                    raise _RefusedError(key_node, "a key must be a plain value, not a list "
                                                  "or a mapping")
                name = _scalar(key_node)
                if name in out:
                    raise _RefusedError(key_node, "given twice in one mapping (first at "
                                                  f"line {lines[name]})")
                lines[name] = key_node.start_mark.line + 1
                out[name] = build(value_node)
        building.discard(key)
        built[key] = out
        return out

    return build(root)


@functools.cache
def _composer():
    """The composer of the dialect: libyaml's parser (when there) with the core schema's
    resolver (nodes only: :func:`_construct` builds the data)."""
    from yaml.nodes import ScalarNode, SequenceNode
    from yaml.resolver import BaseResolver

    try:
        from yaml.cyaml import CParser as Parser  # libyaml
    except ImportError:  # pure Python
        from yaml.composer import Composer as PyComposer
        from yaml.parser import Parser as PyParser
        from yaml.reader import Reader
        from yaml.scanner import Scanner

        class Parser(Reader, Scanner, PyParser, PyComposer):
            def __init__(self, stream):
                Reader.__init__(self, stream)
                Scanner.__init__(self)
                PyParser.__init__(self)
                PyComposer.__init__(self)

    class Composer(Parser, BaseResolver):
        def __init__(self, stream):
            Parser.__init__(self, stream)
            BaseResolver.__init__(self)

        def resolve(self, kind, value, implicit):
            if kind is ScalarNode:
                return _plain_tag(value) if implicit[0] else _CORE + "str"
            return _CORE + ("seq" if kind is SequenceNode else "map")

    return Composer


def _field_of(root, target) -> str:
    """How a message names ``target`` in the node tree ``root``: its dotted path and value
    (``commands[1].t='abc'``), or for a key its mapping's path and its text (``a.b``)."""
    from yaml.nodes import MappingNode, ScalarNode, SequenceNode

    def quoted(path, node):
        value = short(node.value) if isinstance(node, ScalarNode) else "..."
        return f"{path}={value}" if path else value

    stack, seen = [(root, "")], set()
    while stack:
        node, path = stack.pop()
        if node is target:
            return quoted(path, node)
        if id(node) in seen:
            continue
        seen.add(id(node))
        if isinstance(node, MappingNode):
            for key_node, value_node in node.value:
                key = key_node.value if isinstance(key_node, ScalarNode) else "<key>"
                name = f"{path}.{key}" if path else str(key)
                if key_node is target:
                    return name
                stack.append((value_node, name))
        elif isinstance(node, SequenceNode):
            stack += [(child, f"{path}[{k}]") for k, child in enumerate(node.value)]
    return quoted("", target)


def _check_events(yaml, text: str, where: str) -> None:
    """Depth and alias expansion from the event stream (the parser is iterative: no
    recursion, no expansion), before any node is composed."""
    anchors: dict = {}
    stack: list = []  # [anchor, expanded size] of each open collection
    added = 0
    for event in yaml.parse(text, Loader=_loader()):
        if isinstance(event, yaml.CollectionStartEvent):
            stack.append([event.anchor, 1])
            if len(stack) > MAX_YAML_DEPTH:
                raise ConfigError(f"{where}: nested deeper than {MAX_YAML_DEPTH} levels "
                                  f"(at line {event.start_mark.line + 1})")
        elif isinstance(event, yaml.CollectionEndEvent):
            anchor, size = stack.pop()
            if anchor is not None:
                anchors[anchor] = size
            if stack:
                stack[-1][1] += size
        elif isinstance(event, yaml.ScalarEvent | yaml.AliasEvent):
            size = 1
            if isinstance(event, yaml.AliasEvent):
                size = anchors.get(event.anchor, 1)
                added += size
                if added > MAX_ALIAS_NODES:
                    raise ConfigError(f"{where}: the aliases (*name) expand to more than "
                                      f"{MAX_ALIAS_NODES} nodes (at line "
                                      f"{event.start_mark.line + 1}); write the values out")
            elif event.anchor is not None:
                anchors[event.anchor] = 1
            if stack:
                stack[-1][1] += size


def load_yaml_text(text: str, where: str):
    """The data of a YAML text in the dialect above, with the limits above; errors are
    ConfigError naming ``where`` (a file, ``--set KEY=VALUE``) and, for a value the dialect
    refuses, its field (``where: commands[1].t='abc': !!float: not a number (line 3)``)."""
    import yaml

    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(f"{where}: longer than {MAX_YAML_BYTES // 1000} kB, the limit of a "
                          "YAML input")
    root = None
    try:
        _check_events(yaml, text, where)
        composer = _composer()(text)
        try:
            root = composer.get_single_node()
        finally:
            composer.dispose()
        return None if root is None else _construct(root)
    except _RefusedError as err:
        field = _field_of(root, err.node)
        raise ConfigError(clip(f"{where}: {field}: {err.message} (line "
                               f"{err.node.start_mark.line + 1})")) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = f" at line {mark.line + 1}" if mark is not None else ""
        raise ConfigError(clip(f"{where}: invalid YAML{line}: "
                               f"{getattr(err, 'problem', None) or err}")) from None
    except RecursionError:  # the limits above should make this unreachable
        raise ConfigError(f"{where}: nested too deeply") from None


def read_yaml_data(path: str | Path, what: str):
    """The data of the YAML file at ``path``, within the limits above; an empty file is an
    error saying it should hold a mapping of ``what``'s fields."""
    text = read_yaml_text(path)
    if not text.strip():
        raise ConfigError(f"{path}: the file is empty; expected a mapping of {what}'s fields")
    return load_yaml_text(text, str(path))


def check_writable_dir(flag: str, path) -> None:
    """``path`` is (or can be made) a folder we can write in; else one line naming it. Done
    before the work, so that a bad output path costs nothing."""
    import tempfile

    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise ConfigError(f"{flag}={path}: exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise ConfigError(f"{flag}={path}: cannot write there ({err.strerror or err})") from None


def _same_file(a: Path, b: Path) -> bool:
    """One file, through any link: the same real path, or the same inode (a hard link)."""
    try:
        if os.path.realpath(a) == os.path.realpath(b):
            return True
        return a.exists() and b.exists() and a.samefile(b)
    except OSError:
        return False


def check_output_file(flag: str, path: str | None, inputs=()) -> None:
    """An output path that can be written, checked before the work (ConfigError): its folder
    exists, it is not a folder, not one of ``inputs`` (the scenario, --params; through any
    symbolic or hard link) and a file can be created there (``/proc/x`` cannot). Nothing is
    left behind."""
    if path is None:
        return
    target = Path(path)
    parent = target.resolve().parent
    if not parent.is_dir():
        raise ConfigError(f"{flag}={path}: the directory {parent} does not exist")
    if target.is_dir():
        raise ConfigError(f"{flag}={path}: is a folder; give a file name")
    for source in inputs:
        if _same_file(target, Path(source)):
            raise ConfigError(f"{flag}={path}: is the input {source}; it would be "
                              "overwritten")
    try:
        if target.exists():
            with open(target, "ab"):  # appends nothing, truncates nothing
                pass
        else:
            with open(target, "xb"):
                pass
            target.unlink()
    except OSError as err:
        raise ConfigError(f"{flag}={path}: cannot be written ({err.strerror or err})") from None
