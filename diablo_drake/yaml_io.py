"""Typed YAML loading with one-line errors (Drake's loader raises several kinds).

Every YAML text the package reads from a user (scenario files, ``--params``, ``--set``
values) goes through :func:`load_yaml_text`, which refuses, with one :class:`ConfigError`
line, what would hurt before anything is built from it: files over
:data:`MAX_YAML_BYTES`, nesting deeper than :data:`MAX_YAML_DEPTH` and aliases that expand
to more than :data:`MAX_ALIAS_NODES` nodes ("billion laughs"). Messages quote a value
through :func:`short`, at most :data:`MAX_QUOTE` characters.
"""

import reprlib
from pathlib import Path

from diablo_drake.errors import InputError


class ConfigError(InputError):
    """A configuration file or value is invalid; the message names the file and field."""


MAX_YAML_BYTES = 1_000_000  # 1 MB: about 30 000 command breakpoints
MAX_YAML_DEPTH = 64  # nesting levels (the config tree has 5)
MAX_ALIAS_NODES = 10_000  # nodes all the aliases of a document may add by expansion
MAX_QUOTE = 80  # characters of a value an error message quotes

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


def read_yaml_text(path: str | Path) -> str:
    """The text of a YAML file: at most :data:`MAX_YAML_BYTES`, UTF-8, else ConfigError."""
    path = Path(path)
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_YAML_BYTES + 1)
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the file ({err.strerror or err})") from None
    if len(raw) > MAX_YAML_BYTES:
        raise ConfigError(f"{path}: the file is larger than {MAX_YAML_BYTES // 1000} kB, "
                          "the limit of a YAML input")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ConfigError(f"{path}: not UTF-8 text (byte 0x{raw[err.start]:02x} at offset "
                          f"{err.start}); save the file as UTF-8") from None


def _loader():
    import yaml

    return getattr(yaml, "CSafeLoader", yaml.SafeLoader)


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
    """``yaml.safe_load(text)`` with the limits above; errors are ConfigError naming
    ``where`` (a file, ``--set KEY=VALUE``)."""
    import yaml

    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(f"{where}: longer than {MAX_YAML_BYTES // 1000} kB, the limit of a "
                          "YAML input")
    try:
        _check_events(yaml, text, where)
        return yaml.load(text, Loader=_loader())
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


def check_output_file(flag: str, path: str | None, inputs=()) -> None:
    """An output path that can be written, checked before the work (ConfigError): its folder
    exists, it is not a folder, not one of ``inputs`` (the scenario, --params) and a file can
    be created there (``/proc/x`` cannot). Nothing is left behind."""
    if path is None:
        return
    target = Path(path)
    parent = target.resolve().parent
    if not parent.is_dir():
        raise ConfigError(f"{flag}={path}: the directory {parent} does not exist")
    if target.is_dir():
        raise ConfigError(f"{flag}={path}: is a folder; give a file name")
    for source in inputs:
        try:
            same = target.exists() and Path(source).exists() and target.samefile(source)
        except OSError:
            same = False
        if same:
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
