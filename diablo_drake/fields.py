"""Config fields that declare what they allow: each record's field carries its range, choices
or length, and a short description, as dataclass field metadata (:func:`spec`).

The loader's checks, their one-line error messages and the schema table (``docs/config.md``)
are all generated from these declarations, so a range is written once, next to its default::

    @dc.dataclass
    class HeightGains:
        kp: float = spec(300.0, lo=0.0, hi=1e6, unit="1/s^2", doc="stiffness per carried kg")

A range end may be another field's value (:class:`Ref`), e.g. ``hi=sibling("stall_torque_nm")``
or ``lo=at("controllers.balance.leg_length_min_m")`` (a path from the tree's root). Rules that
tie fields together in other ways (two fields set together, sorted breakpoints) are a record's
``check_rules(prefix)`` method, which returns the message of the first broken rule or None.
The unit of a field with no ``unit=`` is read off its name's suffix (``_m``, ``_radps``, ...).

A record that derives from :class:`OpenRecord` also takes records *registered* under names
it does not declare (``ControllersConfig.register("my_law", MyGains)`` makes
``controllers.my_law`` a key of the tree): they are loaded, type-checked and range-checked
as a declared field of that record type would be. Data becomes a record tree through
:func:`diablo_drake.loader.load`.
"""

import copyreg
import dataclasses as dc
import functools
import math
import typing

from diablo_drake.yaml_io import ConfigError, short

_UNITS = (("_mps2", "m/s^2"), ("_radps", "rad/s"), ("_mps", "m/s"), ("_rad", "rad"),
          ("_deg", "deg"), ("_nms", "N m s/rad"), ("_nm", "N m"), ("_kg", "kg"), ("_hz", "Hz"),
          ("_rpm", "rpm"), ("_s", "s"), ("_m", "m"), ("_n", "N"), ("_v", "V"),
          ("_a", "A"))


@dc.dataclass(frozen=True)
class Ref:
    """A range end that is another field's value, times ``scale``, plus ``offset``.

    ``path``: dotted from the tree's root, or a field of the same record (``sibling``).
    ``label``: how the message names it (``allowed (0, stall_torque_nm=17]``); None: the
    message shows the value alone, as for a number."""

    path: str
    scale: float = 1.0
    offset: float = 0.0
    label: str | None = None
    sibling: bool = False

    def value(self, record, root) -> float:
        node = record if self.sibling else root
        for part in self.path.split("."):
            node = getattr(node, part)
        return self.scale * float(node) + self.offset

    def text(self) -> str:
        """How the schema names this end."""
        name = self.label or (f"{self.scale:g} x {self.path}" if self.scale != 1.0
                              else self.path)
        return f"{name} + {self.offset:g}" if self.offset else name


def sibling(name: str, *, scale: float = 1.0, offset: float = 0.0,
            label: str | None = "") -> Ref:
    """A field of the same record; named in the message by its own name unless ``label``."""
    text = name if label == "" else label
    if text and scale != 1.0:
        text = f"{scale:g} x {text}"
    return Ref(name, scale, offset, text, sibling=True)


def at(path: str, *, scale: float = 1.0, label: str | None = None) -> Ref:
    """A field at a dotted path from the tree's root (shown as a value unless ``label``)."""
    return Ref(path, scale, 0.0, label)


@dc.dataclass(frozen=True)
class Spec:
    """What a field allows. Numbers: ``lo``/``hi`` (floats or :class:`Ref`), each end closed
    unless ``lo_open``/``hi_open``. ``choices``: the allowed strings. ``size``: a list of
    exactly that many numbers, each in the range. ``integer``: a whole number in the range.
    ``note``: said after the range, in the schema (and in a length's or an integer's
    message). ``allowed``: the schema's text when it is not the range's (e.g. what null
    means). ``together``: a field of the same record that is null exactly when this one is."""

    lo: float | Ref | None = None
    hi: float | Ref | None = None
    lo_open: bool = False
    hi_open: bool = False
    choices: tuple | None = None
    size: int | None = None
    integer: bool = False
    unit: str = ""
    doc: str = ""
    note: str = ""
    allowed: str = ""
    together: str = ""

    def bounds(self, record, root) -> tuple[float, float]:
        ends = []
        for end, missing in ((self.lo, -math.inf), (self.hi, math.inf)):
            ends.append(missing if end is None else
                        end.value(record, root) if isinstance(end, Ref) else float(end))
        return ends[0], ends[1]

    def check(self, src: str, name: str, value, record=None, root=None) -> None:
        """Raise :class:`ConfigError` (``src: name=value: allowed ...``) if ``value`` is not
        allowed; ``record`` and ``root`` resolve :class:`Ref` ends."""
        if self.choices is not None:
            if value not in self.choices:
                fail(src, f"{name}={short(value)}: allowed {list(self.choices)}")
            return
        if self.size is not None:
            if not isinstance(value, list | tuple) or len(value) != self.size:
                fail(src, f"{name}={short(value)}: expected {self.size} numbers"
                      + (f" {self.note}" if self.note else ""))
            item = dc.replace(self, size=None, note="")
            for i, v in enumerate(value):
                item.check(src, f"{name}[{i}]", v, record, root)
            return
        if self.lo is None and self.hi is None:
            return
        lo, hi = self.bounds(record, root)
        if self.integer:
            if isinstance(value, bool) or not isinstance(value, int) or not lo <= value <= hi:
                fail(src, f"{name}={short(value)}: allowed [{_whole(lo)}, {_whole(hi)}]"
                      + (f" ({self.note})" if self.note else ""))
            return
        check_number(src, name, value, lo, hi, self.lo_open, self.hi_open,
                     _label(self.lo), _label(self.hi))

    def allowed_text(self) -> str:
        """The schema's "allowed" column."""
        if self.allowed:
            return self.allowed
        if self.choices is not None:
            return ", ".join(str(c) for c in self.choices)
        if self.together:
            return f"{self._range_text()}; set {self.together} with it"
        return self._range_text()

    def _range_text(self) -> str:
        if self.lo is None and self.hi is None:
            return ""
        lo = "-inf" if self.lo is None else _end_text(self.lo, self.integer)
        hi = "inf" if self.hi is None else _end_text(self.hi, self.integer)
        text = (f"{'(' if self.lo_open or self.lo is None else '['}{lo}, {hi}"
                f"{')' if self.hi_open or self.hi is None else ']'}")
        if self.size is not None:
            text = f"{self.size} numbers in {text}"
        return f"{text} ({self.note})" if self.note else text


def _label(end) -> str | None:
    return end.label if isinstance(end, Ref) else None


def _end_text(end, integer: bool) -> str:
    if isinstance(end, Ref):
        return end.text()
    return _whole(end) if integer else f"{end:g}"


def _whole(x) -> str:
    return str(int(x)) if math.isfinite(x) else f"{x:g}"


def fail(src: str, message: str):
    """Raise the :class:`ConfigError` of ``message`` about the file (or source) ``src``."""
    raise ConfigError(f"{src}: {message}" if src else message)


def check_number(src, name, value, lo, hi, lo_open=False, hi_open=False, lo_label=None,
                 hi_label=None) -> float:
    """``lo <= value <= hi`` (open ends as asked), finite; else :class:`ConfigError`. An end
    with a label is named in the message (``allowed (0, stall_torque_nm=5]``)."""
    try:
        v = float(value)
    except (TypeError, ValueError, OverflowError):
        v = None
    if v is None:
        fail(src, f"{name}={short(value)}: must be a number")
    if (math.isfinite(v) and (v > lo if lo_open else v >= lo)
            and (v < hi if hi_open else v <= hi)):
        return v
    if lo_label or hi_label:
        lo_s = f"{lo_label}={lo:g}" if lo_label else f"{lo:g}"
        hi_s = f"{hi_label}={hi:g}" if hi_label else f"{hi:g}"
        allowed = f"allowed {'(' if lo_open else '['}{lo_s}, {hi_s}{')' if hi_open else ']'}"
    else:
        allowed = (f"allowed range {'(' if lo_open else '['}{lo:g}, {hi:g}"
                   f"{')' if hi_open else ']'}")
    fail(src, f"{name}={short(value)}: {allowed}")


def spec(default=dc.MISSING, *, default_factory=dc.MISSING, yaml: bool = True, **allowed):
    """A dataclass field with a :class:`Spec` (keywords: its fields) in its metadata."""
    metadata = {"spec": Spec(**allowed), "yaml": yaml}
    if default_factory is not dc.MISSING:
        return dc.field(default_factory=default_factory, metadata=metadata)
    if isinstance(default, list):
        return dc.field(default_factory=lambda: list(default), metadata=metadata)
    return dc.field(default=default, metadata=metadata)


def spec_of(field: dc.Field) -> Spec | None:
    return field.metadata.get("spec")


def unit_of(field: dc.Field) -> str:
    """The declared unit, else the one the name's suffix says."""
    declared = spec_of(field)
    if declared is not None and declared.unit:
        return declared.unit
    return next((u for suffix, u in _UNITS if field.name.endswith(suffix)), "")


# --------------------------------------------------------------------------------------------
# Records: our dataclasses, and Drake's own config structs held in the tree
# --------------------------------------------------------------------------------------------
#: Drake's config structs (pydrake's ``__fields__``) the tree holds: per struct, the fields a
#: file may set (name -> Spec) and those the build sets itself (name -> why).
_STRUCTS: dict[type, tuple[dict, dict]] = {}


def declare_struct(cls, settable: dict[str, Spec], derived: dict[str, str]) -> None:
    """Let the tree hold Drake's config struct ``cls`` (e.g. ``MultibodyPlantConfig``): the
    ``settable`` fields load, check and appear in the schema like our records' fields; the
    ``derived`` ones are set by the build, and a file that sets one is told why."""
    unknown = (set(settable) | set(derived)) - {f.name for f in cls.__fields__}
    if unknown:
        raise ValueError(f"{cls.__name__}: no fields {sorted(unknown)}")
    _STRUCTS[cls] = (dict(settable), dict(derived))
    for cache in (_yaml_fields, _hints, _yaml_names):
        cache.cache_clear()
    copyreg.pickle(cls, _reduce_struct)  # a config crosses to campaign workers by pickle


def derived_fields(cls) -> dict[str, str]:
    """A declared Drake struct's fields that the build sets: name -> why (else empty)."""
    return _STRUCTS[cls][1] if cls in _STRUCTS else {}


def _reduce_struct(struct):
    return _make_struct, (type(struct), {f.name: getattr(struct, f.name)
                                         for f in type(struct).__fields__})


def _make_struct(cls, values: dict):
    return cls(**values)


def is_record(obj) -> bool:
    """A dataclass or a declared Drake struct (class or instance)."""
    cls = obj if isinstance(obj, type) else type(obj)
    return dc.is_dataclass(cls) or cls in _STRUCTS


def yaml_fields(record) -> tuple[dc.Field, ...]:
    """The fields of a record (class or instance) that YAML holds."""
    return _yaml_fields(record if isinstance(record, type) else type(record))


@functools.cache
def _yaml_fields(cls) -> tuple[dc.Field, ...]:
    if cls not in _STRUCTS:
        return tuple(f for f in dc.fields(cls) if f.metadata.get("yaml", True))
    settable, _ = _STRUCTS[cls]
    default, out = cls(), []
    for drake_field in cls.__fields__:
        if drake_field.name in settable:  # a dataclass field in all but its class
            f = dc.field(default=getattr(default, drake_field.name),
                         metadata={"spec": settable[drake_field.name], "yaml": True})
            f.name, f.type = drake_field.name, drake_field.type
            out.append(f)
    return tuple(out)


# --------------------------------------------------------------------------------------------
# Open records: names registered at run time, checked like declared fields
# --------------------------------------------------------------------------------------------
class OpenRecord:
    """A record (a dataclass deriving from this) that also holds records registered under
    names of their own: ``Record.register(name, record_type)``.

    A registered name is a key of the record for :func:`load`, :func:`check_types` and
    :func:`check` (a field of type ``record_type``, its ranges checked like any other) and an
    attribute of every instance (``record.name``: the type's defaults until data sets it).
    Registering a name the record declares is allowed with that field's own type only (it
    names what is there)."""

    _registry: typing.ClassVar[dict]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        cls._registry = {}

    @classmethod
    def register(cls, name: str, record_type: type) -> None:
        """Accept ``name`` as a key holding a ``record_type`` (a dataclass of specs)."""
        if not (isinstance(record_type, type) and dc.is_dataclass(record_type)):
            raise TypeError(f"{cls.__name__}.register({name!r}): {record_type!r} is not a "
                            "dataclass")
        if not (isinstance(name, str) and name.isidentifier()) or name.startswith("_"):
            raise ValueError(f"{cls.__name__}.register: name={name!r}: expected an identifier "
                             "not starting with _")
        if name in _yaml_names(cls):
            declared = _hints(cls)[name]
            if declared is not record_type:
                raise ValueError(f"{cls.__name__}.{name} holds a {declared.__name__}, not a "
                                 f"{record_type.__name__}")
            return
        if hasattr(cls, name):
            raise ValueError(f"{cls.__name__}.register: {name!r} is an attribute of the "
                             "record")
        known = cls._registry.get(name)
        if known is not None and known is not record_type:
            raise ValueError(f"{cls.__name__}.register: {name!r} holds a {known.__name__} "
                             f"already, not a {record_type.__name__}")
        cls._registry[name] = record_type

    @classmethod
    def unregister(cls, name: str) -> None:
        """Forget a registered name (a declared field stays)."""
        cls._registry.pop(name, None)

    @classmethod
    def registered_types(cls) -> dict[str, type]:
        """The registered names and their record types, in registration order."""
        return dict(cls._registry)

    def __getattr__(self, name):  # only for names not found the ordinary way
        record_type = None if name.startswith("_") else type(self)._registry.get(name)
        if record_type is None:
            raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")
        value = record_type()
        self.__dict__[name] = value
        return value


def record_items(record) -> list[tuple[str, object]]:
    """(name, value) of every YAML entry of a record instance: its YAML fields, then (an
    :class:`OpenRecord`) its registered records."""
    items = [(f.name, getattr(record, f.name)) for f in yaml_fields(record)]
    if isinstance(record, OpenRecord):
        items += [(name, getattr(record, name)) for name in type(record)._registry]
    return items


def field_type(cls, key):
    """The type a record's field holds (a registered controller's config class, for an
    :class:`OpenRecord`'s registered key)."""
    hints = _hints(cls)
    if key in hints:
        return hints[key]
    return cls._registry[key]


def field_names(cls) -> tuple[str, ...]:
    """The keys a file may give a record: its YAML fields (and an OpenRecord's registered
    names)."""
    names = _yaml_names(cls)
    if issubclass(cls, OpenRecord):
        names += tuple(cls._registry)
    return names


def check(record, src: str = "", prefix: str = "", root=None) -> None:
    """Raise :class:`ConfigError` for the first field of ``record`` (and the records it holds,
    depth first, in declaration order) that its :class:`Spec` or its record's
    ``check_rules`` refuses, or that is a non-finite float. ``prefix``: the dotted path of
    ``record`` in messages (``"robot.motor."``); ``root``: the tree :class:`Ref` paths start
    from (default ``record``)."""
    root = record if root is None else root
    for f in yaml_fields(record):
        value = getattr(record, f.name)
        name = prefix + f.name
        declared = spec_of(f)
        if declared is not None and value is not None:
            declared.check(src, name, value, record, root)
        if declared is not None and declared.together \
                and (value is None) != (getattr(record, declared.together) is None):
            fail(src, f"{prefix.rstrip('.')}: set both {f.name} and {declared.together}, "
                       "or neither")
        if is_record(value):
            check(value, src, name + ".", root)
        elif isinstance(value, list | tuple):
            for k, item in enumerate(value):
                if is_record(item):
                    check(item, src, f"{name}[{k}].", root)
                else:
                    _check_finite(src, f"{name}[{k}]", item)
        else:
            _check_finite(src, name, value)
    if isinstance(record, OpenRecord):
        for name in type(record)._registry:
            check(getattr(record, name), src, f"{prefix}{name}.", root)
    rules = getattr(record, "check_rules", None)
    message = rules(prefix) if rules is not None else None
    if message:
        fail(src, message)


def _check_finite(src, name, value) -> None:
    # a silent NaN is worse than an error
    if isinstance(value, float) and not math.isfinite(value):
        fail(src, f"{name}={short(value)}: must be finite")


@functools.cache
def _hints(cls) -> dict:
    if cls in _STRUCTS:
        return {f.name: f.type for f in cls.__fields__}
    return typing.get_type_hints(cls)


@functools.cache
def _yaml_names(cls) -> tuple[str, ...]:
    return tuple(f.name for f in yaml_fields(cls))
