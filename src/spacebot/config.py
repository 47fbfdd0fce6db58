"""Configuration as data: loading the ``config/*.yaml`` files and validating values.

Every config file is a ROS 2 parameters file (``/**: ros__parameters: ...``) so the
nodes load it with ``--ros-args --params-file`` and the pure cores read the very same
file through :func:`load_config`. Validation errors are :class:`ConfigError` with one
line that names the file and the dotted key.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import yaml

CONFIG_FILES = ("robot.yaml", "actuators.yaml", "sensors.yaml", "sim.yaml",
                "control.yaml", "observer.yaml")


class ConfigError(ValueError):
    """A bad configuration or scenario value; the message is one line naming file and key."""


def default_config_dir() -> Path:
    """The repository's ``config/`` directory (``SPACEBOT_CONFIG`` overrides)."""
    import os
    env = os.environ.get("SPACEBOT_CONFIG")
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2] / "config"


def parse_override(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` of a ``--set`` option: the dotted key and the value read as YAML
    (``time.actuation_delay_ticks=1``, ``control.nominal_d_q=[17, 28, 5.7, 7.6, 0.44, 0.3, 0.3]``)."""
    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key or not value.strip():
        raise ConfigError(f"--set {text!r}: expected KEY=VALUE, e.g. time.actuation_delay_ticks=1")
    try:
        return key, yaml.safe_load(value)
    except yaml.YAMLError:
        raise ConfigError(f"--set {key}: {value!r} is not a YAML value") from None


def _params_block(doc: Any, path: Path, node: str | None) -> dict:
    """``{top-level key: (value, block)}`` of one params file: its ``/**`` block, then
    the ``node`` block over it (``block``: the one the key was read from)."""
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping at top level")
    out: dict = {}
    for key in ("/**", node):
        if key is None or key not in doc:
            continue
        block = doc[key]
        if not isinstance(block, dict) or "ros__parameters" not in block:
            raise ConfigError(f"{path}: {key}: expected a 'ros__parameters' mapping")
        out.update({k: (v, key) for k, v in (block["ros__parameters"] or {}).items()})
    return out


class Section:
    """A validated view of one mapping of a config or scenario file.

    ``Section(data, source, prefix)`` remembers where it came from so that every
    accessor error reads ``<file>: <prefix.key>: <what is wrong>``.
    """

    def __init__(self, data: Mapping, source: str, prefix: str = ""):
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: {prefix or '<root>'}: expected a mapping")
        self.data = data
        self.source = source
        self.prefix = prefix

    def _key(self, key: str) -> str:
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, msg: str) -> ConfigError:
        return ConfigError(f"{self.source}: {self._key(key)}: {msg}")

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ...) -> Any:
        if key not in self.data:
            if default is ...:
                raise self.error(key, "missing key")
            return default
        return self.data[key]

    def section(self, key: str) -> "Section":
        return Section(self.raw(key), self.source, self._key(key))

    def keys(self):
        return list(self.data.keys())

    def check_keys(self, allowed: Sequence[str]) -> None:
        """Unknown keys are an error, never silently ignored."""
        for k in self.data:
            if k not in allowed:
                raise self.error(str(k), f"unknown key (allowed: {', '.join(allowed)})")

    def float(self, key: str, default: Any = ..., *, positive: bool = False,
              nonneg: bool = False) -> float:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.error(key, f"expected a number, got {v!r}")
        v = float(v)
        if not math.isfinite(v):
            raise self.error(key, f"expected a finite number, got {v}")
        if positive and v <= 0.0:
            raise self.error(key, f"expected a positive number, got {v}")
        if nonneg and v < 0.0:
            raise self.error(key, f"expected a non-negative number, got {v}")
        return v

    def int(self, key: str, default: Any = ..., *, positive: bool = False) -> int:
        v = self.raw(key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            raise self.error(key, f"expected an integer, got {v!r}")
        if positive and v <= 0:
            raise self.error(key, f"expected a positive integer, got {v}")
        return int(v)

    def bool(self, key: str, default: Any = ...) -> bool:
        v = self.raw(key, default)
        if not isinstance(v, bool):
            raise self.error(key, f"expected true or false, got {v!r}")
        return v

    def str(self, key: str, default: Any = ..., *, choices: Sequence[str] | None = None) -> str:
        v = self.raw(key, default)
        if not isinstance(v, str):
            raise self.error(key, f"expected a string, got {v!r}")
        if choices is not None and v not in choices:
            raise self.error(key, f"expected one of {', '.join(choices)}, got {v!r}")
        return v

    def vector(self, key: str, length: int | None = None, default: Any = ..., *,
               positive: bool = False, nonneg: bool = False) -> np.ndarray:
        v = self.raw(key, default)
        return as_vector(v, length, lambda m: self.error(key, m), positive=positive,
                         nonneg=nonneg)

    def str_list(self, key: str, default: Any = ...) -> tuple[str, ...]:
        v = self.raw(key, default)
        if not isinstance(v, (list, tuple)) or not all(isinstance(s, str) for s in v):
            raise self.error(key, f"expected a list of strings, got {v!r}")
        return tuple(v)


def as_vector(v: Any, length: int | None, err, *, positive: bool = False,
              nonneg: bool = False) -> np.ndarray:
    """Validate ``v`` as a finite float vector of ``length``; ``err(msg)`` builds the error."""
    if isinstance(v, (str, bytes)) or not hasattr(v, "__len__"):
        raise err(f"expected a list of numbers, got {v!r}")
    if any(isinstance(x, bool) or not isinstance(x, (int, float, np.floating, np.integer))
           for x in v):
        raise err(f"expected a list of numbers, got {list(v)!r}")
    a = np.asarray(v, dtype=float)
    if length is not None and a.shape != (length,):
        raise err(f"expected {length} numbers, got {a.size}")
    if not np.isfinite(a).all():
        raise err(f"expected finite numbers, got {a.tolist()}")
    if positive and np.any(a <= 0.0):
        raise err(f"expected positive numbers, got {a.tolist()}")
    if nonneg and np.any(a < 0.0):
        raise err(f"expected non-negative numbers, got {a.tolist()}")
    return a


class Config:
    """All ``config/*.yaml`` files of a config directory, merged per top-level key.

    ``cfg.section("observer")`` returns a :class:`Section` whose errors name the file
    the key came from. ``overrides``: the ``(dotted key, value)`` pairs applied on top of
    the files (:meth:`with_value`, ``--set``), in order, for bag metadata.
    """

    overrides: tuple = ()

    def __init__(self, config_dir: str | Path | None = None, node: str | None = None):
        self.dir = Path(config_dir) if config_dir is not None else default_config_dir()
        if not self.dir.is_dir():
            raise ConfigError(f"{self.dir}: config directory not found")
        self._blocks: dict[str, tuple[dict, str]] = {}
        self._origin: dict[str, tuple[str, str]] = {}   # top-level key -> (file name, block)
        for name in CONFIG_FILES:
            path = self.dir / name
            if not path.exists():
                continue
            try:
                doc = yaml.safe_load(path.read_text())
            except yaml.YAMLError as exc:
                raise ConfigError(f"{path}: not valid YAML: {str(exc).splitlines()[0]}") from None
            for key, (value, block) in _params_block(doc, path, node).items():
                self._blocks[key] = (value, str(path))
                self._origin[key] = (name, block)       # (a later file's key wins, as here)

    @classmethod
    def from_params(cls, params: dict, config_dir: str | Path | None = None,
                    source: str = "ros parameters") -> "Config":
        """A Config from a node's parameters (nested dict), paths relative to config_dir."""
        self = cls.__new__(cls)
        self.dir = Path(config_dir) if config_dir is not None else default_config_dir()
        self._blocks = {k: (v, f"{source} ({k})") for k, v in params.items()}
        self._origin = {}
        return self

    def with_value(self, key: str, value: Any) -> "Config":
        """A copy with one existing value replaced, ``key`` dotted from the top level
        (``time.actuation_delay_ticks``): for sweeps over a parameter, in memory. The
        copy's errors name the file the key came from, marked as overridden."""
        import copy
        top, *path = key.split(".")
        if top not in self._blocks or not path:
            raise ConfigError(f"{self.dir}: {key}: no such key to override")
        data, source = self._blocks[top]
        data = copy.deepcopy(data)
        node = data
        for k in path[:-1]:
            if not isinstance(node.get(k), dict):
                raise ConfigError(f"{source}: {key}: no such key to override")
            node = node[k]
        if path[-1] not in node:
            raise ConfigError(f"{source}: {key}: no such key to override")
        if hasattr(value, "tolist"):        # (numpy, from code: plain values, as YAML gives)
            value = value.tolist()
        node[path[-1]] = value
        new = copy.copy(self)
        new._blocks = {**self._blocks, top: (data, f"{source} ({key} overridden)")}
        new.overrides = self.overrides + ((key, value),)
        return new

    def with_overrides(self, pairs) -> "Config":
        """A copy with each ``(key, value)`` of ``pairs`` applied by :meth:`with_value`."""
        cfg = self
        for key, value in pairs:
            cfg = cfg.with_value(key, value)
        return cfg

    def materialize(self, dest: str | Path) -> "Config":
        """This config as files, for processes that read params files (``launch``): the
        config directory copied to ``dest`` (the URDF and the rest with it), each
        overridden value written into the file its key came from (that file rewritten
        by the YAML dumper: its comments are lost), and the Config of the copy."""
        import shutil
        dest = Path(dest)
        applied: dict[str, list[str]] = {}          # file -> "key = value" written into it
        docs: dict[str, Any] = {}
        for key, value in self.overrides:
            top, *path = key.split(".")
            if top not in self._origin:
                raise ConfigError(f"{self.dir}: {key}: not read from a file of {self.dir}")
            name, block = self._origin[top]
            if name not in docs:
                docs[name] = yaml.safe_load((self.dir / name).read_text())
            node = docs[name][block]["ros__parameters"][top]
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = value
            applied.setdefault(name, []).append(f"{key} = {value!r}")
        shutil.copytree(self.dir, dest, dirs_exist_ok=True)
        for name, lines in applied.items():
            (dest / name).write_text(f"# {self.dir / name} with spacebot --set {'; '.join(lines)}\n"
                                     + yaml.safe_dump(docs[name], sort_keys=False))
        out = Config(dest)
        out.overrides = self.overrides
        return out

    def section(self, key: str) -> Section:
        if key not in self._blocks:
            raise ConfigError(f"{self.dir}: no config file defines '{key}' "
                              f"(looked in {', '.join(CONFIG_FILES)})")
        data, source = self._blocks[key]
        return Section(data, source, key)

    def path(self, relative: str) -> Path:
        return (self.dir / relative).resolve()
