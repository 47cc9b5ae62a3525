"""What a sweep runs: the varied keys (axes), the points of their product, and each point's seed.

``--vary KEY=START:STOP:STEP`` is an inclusive range computed in exact decimal arithmetic
(``0.1:0.3:0.1`` gives 0.1, 0.2, 0.3, each the float nearest the decimal); ``--vary KEY=a,b,c``
a list. Values are typed by the parameter's declared type (float, int, bool, str or an enum of
strings), so ``rules.phi=1:1.2:0.1`` is a float axis and ``grid.nx=16,32`` an int axis.

Point seeds. Every point is run with its own ``run.seed``, a pure function of the sweep seed,
the replica index (``--seeds N``: replicas 0 .. N-1) and the point's *values* (not its position in
the grid), through :class:`numpy.random.SeedSequence`. A point therefore gets the same seed in
any executor, with any number of workers, on a restart, and in a sweep whose ranges were
extended. ``common_seed=True`` drops the values from the derivation: every point of replica
``r`` shares one seed (common random numbers, which make differences between points smoother).
"""

from __future__ import annotations

import enum
import hashlib
import itertools
import json
import math
import typing
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from typing import Any, Iterable, Iterator, Mapping, Sequence

import numpy as np

from chuteflow.config import SECTIONS, Config, load_config
from chuteflow.config.fields import field_kind
from chuteflow.config.loading import parse_value
from chuteflow.errors import ConfigError

MAX_POINTS = 1_000_000
SEED_DIM = "seed"
#: keys that cannot be varied (the seed has its own mechanism, ``seeds=N``)
FORBIDDEN = {"run.seed": "vary the seed with the seeds option (N replicas; each point's run.seed is derived from the sweep seed)"}


@dataclass(frozen=True)
class Axis:
    """One varied key: ``key`` ("section.name"), its typed ``values``, ``kind`` (float, int,
    bool, str) and the ``text`` it was given as (for the store's attrs)."""

    key: str
    values: tuple
    kind: str
    text: str = ""

    def __len__(self) -> int:
        return len(self.values)

    @property
    def dim(self) -> str:
        """The store's dimension and coordinate for this key: ``rules.phi`` -> ``rules_phi``, a
        Python identifier (``ds.rules_phi``, ``ds.sel(rules_phi=1.1)``). Unambiguous: no section
        name holds an underscore."""
        return dim_name(self.key)

    def coordinate(self) -> np.ndarray:
        dtype = {"float": np.float64, "int": np.int64, "bool": bool, "str": object}[self.kind]
        return np.array(list(self.values), dtype=dtype)


def dim_name(key: str) -> str:
    """The store dimension of a varied key (``rules.phi`` -> ``rules_phi``); a name that is
    already a dimension is returned as it is."""
    return key.replace(".", "_", 1)


def _field_kind(key: str) -> tuple[str, type | None]:
    """(kind, enum class) of a declared parameter ``section.name``; ConfigError if unknown."""
    parts = key.split(".")
    if len(parts) != 2 or not all(parts):
        raise ConfigError(f"vary key '{key}' must look like section.key (sections: {', '.join(SECTIONS)})")
    section, name = parts
    if section not in SECTIONS:
        raise ConfigError(f"vary key '{key}': no section [{section}]; sections: {', '.join(SECTIONS)}")
    fields = SECTIONS[section].model_fields
    if name not in fields:
        raise ConfigError(f"vary key '{key}' is unknown; allowed keys in [{section}]: {', '.join(fields)}")
    if key in FORBIDDEN:
        raise ConfigError(f"vary {key}: {FORBIDDEN[key]}")
    kind, enum_cls = field_kind(fields[name])
    if kind == "choice":
        return "str", enum_cls
    if kind in ("bool", "int", "float", "str"):
        return kind, None
    ann = fields[name].annotation
    origin = typing.get_origin(ann)
    raise ConfigError(f"vary {key}: parameters of type {getattr(origin, '__name__', ann)} cannot be varied "
                      "(only numbers, booleans, strings and choices)")


def _decimal(text: str, key: str) -> Decimal:
    try:
        d = Decimal(text.strip())
    except InvalidOperation:
        raise ConfigError(f"vary {key}: '{text}' in the range is not a number") from None
    if not d.is_finite():
        raise ConfigError(f"vary {key}: '{text}' in the range is not a finite number")
    return d


def _range(key: str, text: str, kind: str) -> list:
    parts = text.split(":")
    if len(parts) != 3:
        raise ConfigError(f"vary {key}={text}: a range is START:STOP:STEP (STOP included), e.g. 1.0:1.2:0.05")
    if kind not in ("float", "int"):
        raise ConfigError(f"vary {key}={text}: a range needs a numeric parameter; {key} is a {kind}: give a list a,b,c")
    start, stop, step = (_decimal(p, key) for p in parts)
    if step == 0:
        raise ConfigError(f"vary {key}={text}: STEP must not be 0")
    if (stop - start) * step < 0:
        raise ConfigError(f"vary {key}={text}: STEP {parts[2]} goes away from STOP {parts[1]}")
    n = int((stop - start) / step)  # exact decimal division, truncated toward zero
    if n + 1 > MAX_POINTS:
        raise ConfigError(f"vary {key}={text}: {n + 1} values is too many (at most {MAX_POINTS})")
    vals = [start + i * step for i in range(n + 1)]
    if kind == "int":
        if any(v != v.to_integral_value() for v in (start, step)):
            raise ConfigError(f"vary {key}={text}: {key} is an integer parameter: START and STEP must be integers")
        return [int(v) for v in vals]
    return [float(v) for v in vals]


def _coerce(key: str, value: Any, kind: str, enum_cls: type | None):
    if isinstance(value, np.generic):
        value = value.item()
    if enum_cls is not None:
        if isinstance(value, enum.Enum):
            value = value.value
        allowed = [m.value for m in enum_cls]
        if value not in allowed:
            raise ConfigError(f"vary {key}: {value!r} is not allowed: expected one of {', '.join(map(str, allowed))}")
        return str(value)
    if kind == "float":
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"vary {key}: {value!r} is not a number")
        if not math.isfinite(float(value)):
            raise ConfigError(f"vary {key}: {value!r} is not a finite number")
        return float(value)
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, (int, float)) or float(value) != int(value):
            raise ConfigError(f"vary {key}: {value!r} is not an integer ({key} is an integer parameter)")
        return int(value)
    if kind == "bool":
        if isinstance(value, bool):
            return value
        if isinstance(value, (int, str)) and str(value).lower() in ("1", "0", "yes", "no", "on", "off", "true", "false"):
            return str(value).lower() in ("1", "yes", "on", "true")
        raise ConfigError(f"vary {key}: {value!r} is not a boolean (true or false)")
    return str(value)


def make_axis(key: str, spec: Any) -> Axis:
    """An :class:`Axis` from a key and a spec: ``"START:STOP:STEP"``, ``"a,b,c"``, one value or a
    sequence (list, tuple, numpy array) of values."""
    key = key.strip()
    kind, enum_cls = _field_kind(key)
    if isinstance(spec, str):
        text = spec.strip()
        if not text:
            raise ConfigError(f"vary {key}: no values given")
        if ":" in text and kind in ("float", "int"):
            values = _range(key, text, kind)
        else:
            values = [_coerce(key, parse_value(t.strip()) if kind != "str" else t.strip(), kind, enum_cls)
                      for t in text.split(",")]
    else:
        seq = list(np.asarray(spec).ravel()) if isinstance(spec, np.ndarray) else (
            list(spec) if isinstance(spec, (list, tuple, range)) else [spec])
        if not seq:
            raise ConfigError(f"vary {key}: no values given")
        values = [_coerce(key, v, kind, enum_cls) for v in seq]
        text = ",".join(_canonical(v) for v in values)
    if len(set(values)) != len(values):
        dup = next(v for v in values if values.count(v) > 1)
        raise ConfigError(f"vary {key}: the value {dup!r} is given twice")
    return Axis(key, tuple(values), kind, text)


def parse_vary(items: Iterable[str] | Mapping[str, Any]) -> list[Axis]:
    """Axes from ``["KEY=SPEC", ...]`` (the CLI's ``--vary``) or ``{KEY: spec or values}``."""
    axes: list[Axis] = []
    if isinstance(items, Mapping):
        pairs = list(items.items())
    else:
        pairs = []
        for item in items:
            if "=" not in item:
                raise ConfigError(f"vary item '{item}' must look like KEY=START:STOP:STEP or KEY=v1,v2,...")
            k, _, v = item.partition("=")
            pairs.append((k.strip(), v))
    for k, v in pairs:
        if any(a.key == k for a in axes):
            raise ConfigError(f"vary key {k} is given twice")
        axes.append(make_axis(k, v))
    if not axes:
        raise ConfigError("a sweep needs at least one varied key (KEY=...)")
    return axes


def _canonical(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def point_seed(sweep_seed: int, values: Mapping[str, Any], replica: int = 0, *, common: bool = False) -> int:
    """The ``run.seed`` of one point (a 63-bit integer): a hash of the sweep seed, the replica
    index and (unless ``common``) the point's values ``{key: value}``, whatever their order."""
    words = [int(sweep_seed) & 0xFFFFFFFF, (int(sweep_seed) >> 32) & 0xFFFFFFFF, int(replica) & 0xFFFFFFFF]
    if not common:
        text = json.dumps(sorted((k, _canonical(v)) for k, v in values.items()))
        digest = hashlib.sha256(text.encode()).digest()
        words += [int.from_bytes(digest[i:i + 4], "little") for i in range(0, 32, 4)]
    state = np.random.SeedSequence(words).generate_state(2, np.uint32)
    return int(((int(state[0]) << 32) | int(state[1])) >> 1)


@dataclass(frozen=True)
class Point:
    """One point of a sweep: its ``index`` in the store (one per dim), its ``values`` by key,
    ``replica`` (0 without ``seeds``) and derived ``seed``."""

    index: tuple[int, ...]
    values: dict
    replica: int
    seed: int

    def label(self) -> str:
        s = " ".join(f"{k}={_canonical(v)}" for k, v in self.values.items())
        return s + (f" seed={self.replica}" if len(self.index) > len(self.values) else "")


@dataclass(frozen=True)
class SweepSpec:
    """A sweep: the base configuration, the axes, replicas and the sweep seed."""

    base: Config
    axes: tuple[Axis, ...]
    seeds: int | None = None
    sweep_seed: int = 0
    common_seed: bool = False

    @classmethod
    def build(cls, config, vary, *, seeds: int | None = None, seed: int | None = None,
              common_seed: bool = False, overrides=()) -> "SweepSpec":
        base = load_config(config, overrides=overrides)
        axes = tuple(parse_vary(vary))
        if seeds is not None and (isinstance(seeds, bool) or int(seeds) < 1):
            raise ConfigError(f"seeds {seeds}: the number of seeds must be >= 1")
        sweep_seed = base.run.seed if seed is None else int(seed)
        if not 0 <= sweep_seed < 2**63:
            raise ConfigError(f"seed {seed}: must be in 0 .. 2**63-1")
        spec = cls(base, axes, None if seeds is None else int(seeds), sweep_seed, bool(common_seed))
        if spec.size > MAX_POINTS:
            raise ConfigError(f"the sweep has {spec.size} points: too many (at most {MAX_POINTS})")
        return spec

    @property
    def dims(self) -> tuple[str, ...]:
        return tuple(a.dim for a in self.axes) + ((SEED_DIM,) if self.seeds is not None else ())

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(len(a) for a in self.axes) + ((self.seeds,) if self.seeds is not None else ())

    @property
    def size(self) -> int:
        return math.prod(self.shape)

    def points(self) -> Iterator[Point]:
        """Every point, in C order of the store's dims."""
        for index in itertools.product(*(range(n) for n in self.shape)):
            yield self.point(index)

    def point(self, index: Sequence[int]) -> Point:
        index = tuple(int(i) for i in index)
        values = {a.key: a.values[i] for a, i in zip(self.axes, index)}
        replica = index[-1] if self.seeds is not None else 0
        return Point(index, values, replica, point_seed(self.sweep_seed, values, replica, common=self.common_seed))

    def point_config(self, point: Point, *, threads: int | None = None) -> Config:
        """The full configuration of a point: the base, the point's values, its seed."""
        overrides: dict[str, Any] = {**point.values, "run.seed": point.seed}
        if threads is not None:
            overrides["run.threads"] = int(threads)
        try:
            return load_config(self.base, overrides=overrides)
        except ConfigError as exc:
            raise ConfigError(f"sweep point {point.label()}: {exc}") from None

    def validate(self) -> None:
        """Check every point's configuration (bounds, geometry) before anything runs."""
        for p in self.points():
            self.point_config(p)

    def describe(self) -> dict:
        """The JSON-ready description stored in the store's attrs (and compared on restart)."""
        return {
            "vary": [{"key": a.key, "kind": a.kind, "text": a.text, "values": list(a.values)} for a in self.axes],
            "seeds": self.seeds,
            "sweep_seed": self.sweep_seed,
            "common_seed": self.common_seed,
        }
