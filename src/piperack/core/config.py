"""Typed configuration loaded from ROS 2 parameter YAML.

Every configuration file of piperack is a ROS 2 parameter file::

    node_name:            # or /** for parameters shared by every node
      ros__parameters:
        section:
          key: value

so the same file drives `ros2 run ... --ros-args --params-file` and an offline run.  This module turns
such a file into frozen dataclasses, strictly: an unknown key, a missing required key or a value of the
wrong type raises :class:`ConfigError` naming the key path and the file.
"""
from __future__ import annotations

import dataclasses
import math
import os
import types
import typing
from pathlib import Path
from typing import Any, Iterable, Mapping, TypeVar

import yaml

T = TypeVar('T')

SHARED_NODE = '/**'


class ConfigError(ValueError):
    """A configuration value is missing, unknown, or of the wrong type (message names key and file)."""


class InfeasibleError(RuntimeError):
    """A well-formed configuration asks for what cannot be done (no collision-free plan, no arm reference).

    The base of the core's feasibility errors, so that a node tells them from a bug (:data:`REFUSALS`).
    """


# A node refuses its configuration (exit status 2, one line the launcher quotes) for these; anything
# else is a failure whose stack matters.
REFUSALS: tuple[type[Exception], ...] = (ConfigError, InfeasibleError)
REFUSAL_MARKER = 'piperack refusal: '


def refusal_line(exc: BaseException) -> str:
    """The one line a node ends its log with when it refuses its configuration.

    The marker lets the launcher pick it out of the log (:func:`refusal_reason`); newlines are folded
    so the reason stays one line.
    """
    return REFUSAL_MARKER + ' '.join(f'{type(exc).__name__}: {exc}'.split())


def refusal_reason(lines: Iterable[str]) -> str | None:
    """The reason of the last :func:`refusal_line` among ``lines`` (a node's log), None without one."""
    reasons = [line[len(REFUSAL_MARKER):] for line in lines if line.startswith(REFUSAL_MARKER)]
    return reasons[-1] if reasons else None


def yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error in one line: what is wrong and where (PyYAML's own text spans several lines)."""
    mark = getattr(exc, 'problem_mark', None)
    problem = getattr(exc, 'problem', None) or str(exc)
    where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark is not None else ''
    return ' '.join(f'{problem}{where}'.split())


def read_yaml(path: Path, missing: str, error: type[Exception] = ConfigError) -> Any:
    """The YAML document of ``path``.

    ``error`` names the file, in one line, when it is absent (``missing``), a directory, unreadable or
    not YAML: the command line reports it as it is.
    """
    if path.is_dir():
        raise error(f'{path}: is a directory, not a file')
    if not path.is_file():
        raise error(f'{path}: {missing}')
    try:
        return yaml.safe_load(path.read_text())
    except OSError as exc:
        raise error(f'{path}: cannot read: {exc.strerror}') from exc
    except UnicodeDecodeError as exc:
        raise error(f'{path}: not a text file ({exc.reason} at byte {exc.start})') from exc
    except yaml.YAMLError as exc:
        raise error(f'{path}: not valid YAML: {yaml_problem(exc)}') from exc


def check_input_file(path: Path, what: str = '') -> Path:
    """``path``, when it is an existing file; ConfigError naming it (and the argument ``what``) otherwise."""
    if not path.is_file():
        kind = 'is a directory, not a file' if path.is_dir() else 'no such file'
        raise ConfigError(f'{what} {path}: {kind}'.lstrip())
    return path


def check_output_dir(path: Path, what: str) -> Path:
    """``path``, when it can be the output directory given as ``what`` (e.g. ``--out``).

    That is a directory, or absent under a writable one; ConfigError otherwise, before anything is written.
    """
    if path.exists() and not path.is_dir():
        raise ConfigError(f'{what} {path}: exists and is not a directory')
    _check_creatable(path, what)
    return path


def check_output_file(path: Path, what: str) -> Path:
    """``path``, when it can be the output file given as ``what``.

    That is not a directory, in a directory that is or can be created; ConfigError otherwise, before any
    work is done.
    """
    if path.is_dir():
        raise ConfigError(f'{what} {path}: is a directory, not a file')
    _check_creatable(path.parent, what)
    return path


def _check_creatable(path: Path, what: str) -> None:
    """The nearest existing ancestor of ``path`` (itself included) must be a directory one may write in."""
    existing = next(p for p in (path, *path.parents) if p.exists() or p == p.parent)
    if not existing.is_dir():
        raise ConfigError(f'{what} {path}: {existing} is not a directory')
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f'{what} {path}: {existing} is not writable')


def read_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ROS 2 parameter YAML file into ``{node_name: parameters}``.

    A block keyed by a node's full name, ``/robot1/mpc_node``, is the node ``mpc_node``'s).

    Raises ConfigError if the file is missing, is not YAML, or is not in ``node: ros__parameters:`` form.
    """
    path = Path(path)
    raw = read_yaml(path, 'configuration file not found')
    if raw is None:
        return {}
    if not isinstance(raw, dict):
        raise ConfigError(f'{path}: top level must map node names to "ros__parameters"')
    nodes: dict[str, dict[str, Any]] = {}
    for node, body in raw.items():
        if not isinstance(body, dict) or set(body) != {'ros__parameters'}:
            raise ConfigError(f'{path}: node "{node}" must contain exactly one key "ros__parameters"')
        params = body['ros__parameters'] or {}
        if not isinstance(params, dict):
            raise ConfigError(f'{path}: "{node}.ros__parameters" must be a mapping')
        name = str(node)
        # A node block may be keyed by the node's full name (/robot1/mpc_node: a namespaced run).
        nodes[name.rsplit('/', 1)[-1] if name.startswith('/') and name != SHARED_NODE else name] = params
    return nodes


def merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep-merge two parameter trees; values of ``override`` win."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def node_parameters(path: str | Path, node: str) -> dict[str, Any]:
    """Parameters of ``node`` in the file: the shared ``/**`` block merged with the node's own block."""
    nodes = read_parameter_file(path)
    return merge(nodes.get(SHARED_NODE, {}), nodes.get(node, {}))


def flatten(tree: Mapping[str, Any], prefix: str = '') -> dict[str, Any]:
    """Flatten a parameter tree to ROS 2 dotted names (``mpc.horizon``)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f'{prefix}{key}'
        if isinstance(value, Mapping):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def unflatten(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Inverse of :func:`flatten`."""
    tree: dict[str, Any] = {}
    for name, value in flat.items():
        node = tree
        *parents, leaf = name.split('.')
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def _type_name(tp: Any) -> str:
    return getattr(tp, '__name__', None) or str(tp).replace('typing.', '')


def _convert(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and convert it (lists to tuples, ints to floats)."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[0] if len(errors) == 1 else f'{where}: {value!r} matches none of {tp}')
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f'{where}: {value!r} is not one of {list(args)}')
        return value
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        if not isinstance(value, Mapping):
            raise ConfigError(f'{where}: expected a mapping for {tp.__name__}, got {type(value).__name__}')
        return build(tp, value, where)
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{where}: expected a list, got {type(value).__name__} {value!r}')
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ConfigError(f'{where}: expected {len(args)} values, got {len(value)}')
            return tuple(_convert(v, a, f'{where}[{i}]') for i, (v, a) in enumerate(zip(value, args)))
        item = args[0] if args else Any
        return tuple(_convert(v, item, f'{where}[{i}]') for i, v in enumerate(value))
    if origin is dict or tp is dict:
        if not isinstance(value, Mapping):
            raise ConfigError(f'{where}: expected a mapping, got {type(value).__name__}')
        vt = args[1] if args else Any
        return {str(k): _convert(v, vt, f'{where}.{k}') for k, v in value.items()}
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{where}: expected bool, got {type(value).__name__} {value!r}')
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{where}: expected a number, got {type(value).__name__} {value!r}')
        if not math.isfinite(value):
            raise ConfigError(f'{where}: expected a finite number, got {value!r}')
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{where}: expected an integer, got {type(value).__name__} {value!r}')
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f'{where}: expected a string, got {type(value).__name__} {value!r}')
        return value
    raise ConfigError(f'{where}: unsupported field type {_type_name(tp)}')


def build(cls: type[T], data: Mapping[str, Any], where: str = '') -> T:
    """Build dataclass ``cls`` from a mapping, strictly.

    ``where`` prefixes every error (``file.yaml: mpc.horizon``).  Fields with defaults may be omitted.
    A dataclass may define ``validate(self)`` raising ValueError for out-of-range values; its message
    is re-raised as ConfigError with the location.
    """
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(typing.cast(Any, cls)) if f.init}
    unknown = sorted(set(data) - set(fields))
    sep = '.' if where and not where.endswith(': ') else ''
    if unknown:
        known = ', '.join(sorted(fields))
        raise ConfigError(f'{where}{sep}{unknown[0]}: unknown key (known keys: {known})')
    kwargs = {}
    for name, field in fields.items():
        key = f'{where}{sep}{name}'
        if name in data:
            kwargs[name] = _convert(data[name], hints[name], key)
        elif field.default is dataclasses.MISSING and field.default_factory is dataclasses.MISSING:
            raise ConfigError(f'{key}: required key is missing')
    obj = cls(**kwargs)
    validate = getattr(obj, 'validate', None)
    if callable(validate):
        try:
            validate()
        except ValueError as exc:
            raise ConfigError(f'{where}: {exc}' if where else str(exc)) from exc
    return obj


def load(cls: type[T], path: str | Path, node: str, section: str | None = None,
         overrides: Mapping[str, Any] | None = None) -> T:
    """Load ``cls`` from ``node`` (merged with ``/**``) in a parameter file.

    ``section`` selects a sub-tree (``'mpc'``); ``overrides`` are dotted names relative to it.
    """
    params = node_parameters(path, node)
    where = f'{path}: '
    if section is not None:
        if section not in params:
            raise ConfigError(f'{path}: {section}: required section is missing (node "{node}")')
        params = params[section]
        where = f'{path}: {section}'
    if overrides:
        params = merge(params, unflatten(overrides))
    return build(cls, params, where)


def attribute(obj: Any, path: str) -> Any:
    """The value at dotted ``path`` in a dataclass tree (``noise.theta`` of a PlantParams)."""
    for part in path.split('.'):
        obj = getattr(obj, part)
    return obj


def to_dict(obj: Any) -> Any:
    """Dataclass tree to plain YAML/JSON-able values (tuples become lists)."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (list, tuple)):
        return [to_dict(v) for v in obj]
    if isinstance(obj, dict):
        return {k: to_dict(v) for k, v in obj.items()}
    return obj
