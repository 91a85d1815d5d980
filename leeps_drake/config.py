"""Typed configuration: dataclass schemas loaded with pydrake's `yaml_load_typed`.

An unknown key fails loudly with its name. Overrides come as a YAML string merged over the file
(as hardware_sim.py's --scenario_text does). A config is never mutated after loading: derive a
new one with `dataclasses.replace`.
"""

import dataclasses
import os
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import TypeVar

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from leeps_drake.checks import check_number
from leeps_drake.systems.pd_controller import PdConfig

T = TypeVar("T")

CONTACT_MODELS = ("point", "hydroelastic_with_fallback", "hydroelastic")
TERRAIN_KINDS = ("flat", "rough", "slope", "stairs", "rock_jumbles", "stepping_stones", "tunnel",
                 "barrier", "gap", "log_bridge", "course")


@dataclass
class PhysicsConfig:
    """MultibodyPlant settings. SAP is required by the built-in PD (drake_bench.md)."""

    time_step: float = 0.02  # [s] physics step; 0.01 and 0.005 are also stable
    discrete_contact_approximation: str = "sap"
    # [-] SAP regularizes contacts stiffer than this (x the time step) toward near-rigid; at
    # Drake's 1.0 and dt 0.02 a standing A1's foot spheres sank 13.6 mm of their 20 mm radius
    # (0.4 mm at 0.1, same physics cost; touchdown still sinks ~1 cm: contact is only detected
    # once penetrating, see README)
    sap_near_rigid_threshold: float = 0.1
    # [-] Coulomb friction of the terrain. The robot's geometries keep Drake's default 1.0; in
    # the training env its feet get the episode's friction combined against this one
    friction: float = 1.0
    # MultibodyPlantConfig.contact_model. No geometry here has hydroelastic properties, so
    # Drake's default "hydroelastic_with_fallback" computes every contact as a point pair anyway,
    # after trying contact surfaces first: "point" gives bitwise the same states (100 steps of 16
    # envs on all ten kinds) and steps the ten kinds 1.08x faster (paired in one process;
    # benchmarks/results/contact_model.txt).
    contact_model: str = "point"

    def __post_init__(self):
        self.validate()

    def validate(self):
        check_number("scene.physics.time_step", self.time_step, low=0.0, low_open=True)
        check_number("scene.physics.friction", self.friction, low=0.0, low_open=True)
        check_number("scene.physics.sap_near_rigid_threshold", self.sap_near_rigid_threshold,
                     low=0.0)
        if self.contact_model not in CONTACT_MODELS:
            raise ValueError(f"unknown contact_model {self.contact_model!r}; known: "
                             f"{', '.join(CONTACT_MODELS)}")


@dataclass
class TerrainConfig:
    """Which tile to build."""

    kind: str = "flat"  # one of TERRAIN_KINDS
    difficulty: float = 0.0  # [0, 1]
    seed: int = 0

    def __post_init__(self):
        self.validate()

    def validate(self):
        if self.kind not in TERRAIN_KINDS:
            raise ValueError(f"unknown terrain {self.kind!r}; known: {', '.join(TERRAIN_KINDS)}")
        if not 0.0 <= self.difficulty <= 1.0:
            raise ValueError(f"terrain difficulty {self.difficulty} is outside [0, 1]")


@dataclass
class SceneConfig:
    """Everything `scene.build_scene` needs."""

    physics: PhysicsConfig = field(default_factory=PhysicsConfig)
    pd: PdConfig = field(default_factory=PdConfig)
    terrain: TerrainConfig = field(default_factory=TerrainConfig)
    spawn_height: float = 0.32  # [m] base height above the ground under the start at reset


def load_config(schema: type[T], path=None,
                overrides=None) -> T:
    """Loads `schema` from a YAML file (or its defaults), then merges a YAML override string.

    `path` may also be a list of files: each merges over the ones before it (an overlay such as
    training/configs/flat_sprint.yaml over teacher.yaml), keys it does not name keep theirs."""
    cfg = schema()
    paths = [] if path is None else [path] if isinstance(path, (str, os.PathLike)) else path
    for p in map(Path, paths):
        if not p.is_file():
            raise FileNotFoundError(f"config file {p} does not exist")
        cfg = _load(lambda: yaml_load_typed(schema=schema, filename=str(p), defaults=cfg),
                    str(p), schema, lambda: p.read_text())
    return override_config(cfg, overrides)


def override_config(cfg: T, overrides=None, where: str = "--set overrides") -> T:
    """`cfg` with a YAML override string merged over it (a new object; `cfg` is unchanged),
    validated. `where` names the string's origin in the error message."""
    if overrides:
        cfg = _load(lambda: yaml_load_typed(schema=type(cfg), data=overrides, defaults=cfg),
                    where, type(cfg), lambda: overrides)
    validate(cfg)
    return cfg


def validate(cfg) -> None:
    """Calls `validate()` on every nested dataclass that has one (yaml loading skips
    __post_init__ when it merges into defaults)."""
    if not dataclasses.is_dataclass(cfg):
        return
    for f in dataclasses.fields(cfg):
        validate(getattr(cfg, f.name))
    if hasattr(cfg, "validate"):
        cfg.validate()


def _load(fn, where: str, schema, text):
    """fn() (pydrake's typed load), after a check of the YAML `text()` against `schema`'s field
    types: pydrake names no field for a value of the wrong type, and reads a string where a list
    goes as a list of its characters."""
    try:
        misfit = _misfit(schema, yaml.safe_load(text()), "")
        if misfit:
            raise ValueError(misfit)
        return fn()
    except (RuntimeError, ValueError, TypeError, KeyError, AssertionError, yaml.YAMLError) as e:
        msg = str(e).splitlines()[0] if str(e) else type(e).__name__
        mark = getattr(e, "problem_mark", None)
        if isinstance(e, yaml.MarkedYAMLError) and mark is not None:
            msg = f"{e.problem} at line {mark.line + 1}, column {mark.column + 1}"
        raise ValueError(f"bad config in {where}: {msg}") from None


def _misfit(schema, data, prefix: str) -> str | None:
    """'<field>: expected <type>, got <value>' for the first value in `data` (parsed YAML) that
    does not fit its field of dataclass `schema`; None if none is found."""
    if not (dataclasses.is_dataclass(schema) and isinstance(data, dict)):
        return None
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        hint, name = hints.get(key), f"{prefix}{key}"
        if hint is None:
            continue
        if dataclasses.is_dataclass(hint):
            found = (_misfit(hint, value, f"{name}.") if isinstance(value, dict)
                     else f"{name}: expected a mapping, got {value!r}")
        else:
            found = _misfit_value(name, hint, value)
        if found:
            return found
    return None


def _misfit_value(name: str, hint, value) -> str | None:
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin is list:
        if not isinstance(value, list):
            return f"{name}: expected a list, got {value!r}"
        return next((m for v in value if (m := _misfit_value(name, args[0], v))), None) \
            if args else None
    if origin is dict:
        if not isinstance(value, dict):
            return f"{name}: expected a mapping, got {value!r}"
        return next((m for k, v in value.items()
                     if (m := _misfit_value(f"{name}.{k}", args[1], v))), None) if args else None
    if hint is float and not (isinstance(value, (int, float)) and not isinstance(value, bool)):
        return f"{name}: expected a number, got {value!r}"
    if hint is int and not (isinstance(value, int) and not isinstance(value, bool)):
        return f"{name}: expected an integer, got {value!r}"
    if hint is str and not isinstance(value, str):
        return f"{name}: expected a string, got {value!r}"
    return None


def dump_config(cfg) -> str:
    return yaml_dump_typed(cfg)


def save_config(cfg, run_dir: str | Path, name: str = "config.yaml") -> Path:
    """Writes cfg's YAML to run_dir/name atomically (a temporary file, then os.replace)."""
    path = Path(run_dir) / name
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(dump_config(cfg))
    os.replace(tmp, path)
    return path


def replace(cfg: T, **changes) -> T:
    return dataclasses.replace(cfg, **changes)
