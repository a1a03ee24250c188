"""Typed YAML loading with one-line errors (Drake's loader raises several kinds)."""

from pathlib import Path


class ConfigError(ValueError):
    """A configuration file or value is invalid; the message names the file and field."""


def load_typed_yaml(schema, path: str | Path, defaults):
    """``yaml_load_typed`` of ``path`` over ``defaults``; unknown keys are an error."""
    import yaml
    from pydrake.common.yaml import yaml_load_typed

    try:
        if not Path(path).read_text().strip():
            raise ConfigError(f"{path}: the file is empty; expected a mapping of "
                              f"{schema.__name__}'s fields") from None
        return yaml_load_typed(
            schema=schema, filename=str(path), defaults=defaults, allow_schema_with_no_yaml=True
        )
    except ConfigError:
        raise
    except OSError as err:
        raise ConfigError(f"{path}: cannot read the file ({err.strerror})") from None
    except yaml.YAMLError as err:
        where = getattr(err, "problem_mark", None)
        line = f" at line {where.line + 1}" if where is not None else ""
        raise ConfigError(f"{path}: invalid YAML{line}: {getattr(err, 'problem', err)}") from None
    except (RuntimeError, SystemExit, ValueError, TypeError, AssertionError) as err:
        raise ConfigError(f"{path}: {err}") from None
