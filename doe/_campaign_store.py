"""The on-disk layout of a campaign folder, and the combined campaign Dataset.

A campaign folder holds::

    campaign.json    manifest: schema, fingerprint, factor values, run labels,
                     base seed, the caller's fingerprint extra (what else makes
                     the campaign, e.g. the backend) and attrs (written before
                     any run)
    design.nc        the design as given (attrs made netCDF-safe)
    run_00001.nc     one file per finished run, named by its run label
    campaign.nc      the combined Dataset, rewritten at the end of each call

Every file is written under a temporary name in the same folder (a name that
starts with ``.`` and ends with ``.tmp``) and then renamed with
:func:`os.replace`, which is atomic on POSIX and Windows file systems: a file
named ``run_NNNNN.nc`` is always complete, and a killed campaign leaves at most
a stray temporary file, which no reader mistakes for a run.

Nothing here knows about executors; :mod:`doe.campaign` drives the runs.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import uuid
import warnings
from dataclasses import dataclass
from numbers import Number
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import xarray as xr

__all__ = [
    "CAMPAIGN_SCHEMA",
    "CampaignError",
    "DesignPoints",
    "atomic_netcdf",
]

#: Schema of the combined campaign Dataset (``campaign.nc``) and of ``campaign.json``.
CAMPAIGN_SCHEMA = "graincal.campaign/1"
#: Schema of one run file (``run_NNNNN.nc``).
RUN_SCHEMA = "graincal.campaign_run/1"

MANIFEST = "campaign.json"
DESIGN_FILE = "design.nc"
COMBINED_FILE = "campaign.nc"
_RUN_FILE = re.compile(r"^run_(\d+)\.nc$")
_TMP_SUFFIX = ".tmp"

#: Per-run variables of the combined Dataset, stored as attrs of each run file.
RUN_INFO = ("status", "status_reason", "error", "failure", "wall_time_s", "seed",
            "package_version")
#: Global attrs of a run file that run_campaign writes (an evaluate attr with one
#: of these names is kept as ``evaluate_<name>``).
RUN_ATTRS = frozenset(RUN_INFO + ("schema_version", "run", "campaign_fingerprint"))
#: Global attrs of the combined Dataset that run_campaign writes (callers may not set them).
CAMPAIGN_ATTRS = frozenset(
    {
        "schema_version",
        "package_version",
        "campaign_fingerprint",
        "seed",
        "n_runs",
        "n_ok",
        "n_failed",
        "n_other",
        "n_missing",
        "missing_runs",
        "design_schema_version",
        "fingerprint_extra",
    }
)
#: Statuses run_campaign itself gives; evaluate may return any other (``'no_discharge'``).
OK, FAILED, MISSING = "ok", "failed", "missing"
#: What a ``'failed'`` run's ``failure`` attr says went wrong: ``evaluate`` itself (it raised
#: or returned something unusable; a result, evaluated again only on request), or the
#: environment it ran in (its worker process died, the pool or executor broke; evaluated
#: again by every call). Run files written before this attr existed read as ``''``.
FAILURE_EVALUATE, FAILURE_ENVIRONMENT = "evaluate", "environment"

# Significant digits of the factor values in the fingerprint: far below any
# physical resolution, far above float64 noise from a CSV or a coded->natural map.
_FINGERPRINT_DIGITS = 12


class CampaignError(RuntimeError):
    """A results folder does not hold the campaign it is asked to hold.

    Raised when a results folder already holds a different campaign (another
    design, base seed or attrs), when a run file in it belongs to another
    campaign, or when a folder given to :func:`doe.load_campaign` is not a
    campaign folder.
    """


def param_error(name: str, where: str, constraint: str, value: object, cls=ValueError,
                *, described: bool = False):
    """The project's error template; ``described=True`` shows ``value`` as words, not repr."""
    shown = value if described else repr(value)
    return cls(f"The {name!r} parameter of {where} must be {constraint}. Got {shown} instead.")


# --------------------------------------------------------------------------- design


@dataclass(frozen=True)
class DesignPoints:
    """The factor values of a design, as a campaign sees them.

    Attributes
    ----------
    factors : tuple of str
        Factor variable names, in the design's variable order.
    labels : tuple of int
        Run label of each design row: the design's integer ``run`` coordinate
        (1..n for doe designs), or 0..n-1 if it has none. Run files are named
        by label and each run's seed is ``base seed + label``.
    values : ndarray, shape (n_runs, n_factors)
        Natural factor values [each factor's units].
    """

    factors: tuple[str, ...]
    labels: tuple[int, ...]
    values: np.ndarray

    def point(self, i: int) -> dict[str, float]:
        """Factor name -> natural value of design row ``i`` (a position, not a label)."""
        return {f: float(v) for f, v in zip(self.factors, self.values[i])}

    def fingerprint_payload(self, seed: int) -> dict[str, Any]:
        return {
            "factors": {
                f: [_round(v) for v in self.values[:, j]] for j, f in enumerate(self.factors)
            },
            "runs": list(self.labels),
            "seed": int(seed),
        }


def _round(v: float) -> float:
    return float(f"{float(v):.{_FINGERPRINT_DIGITS}g}")


def _is_number_dtype(dtype: np.dtype) -> bool:
    return dtype.kind in "iuf"


def design_points(design: object, where: str) -> DesignPoints:
    """Validate a design Dataset and take its factors, run labels and values."""
    if not isinstance(design, xr.Dataset):
        raise param_error(
            "design", where, "an xarray.Dataset with dimension 'run' (e.g. from doe.full_factorial)",
            f"a {type(design).__name__}", TypeError, described=True,
        )
    if "run" not in design.dims:
        raise param_error(
            "design", where, "a Dataset with dimension 'run'", f"dims {tuple(design.dims)}",
            described=True,
        )
    n = design.sizes["run"]
    if n < 1:
        raise param_error("design", where, "a Dataset with at least one run", "0 runs",
                          described=True)
    factors = [v for v in design.data_vars if design[v].attrs.get("role") == "factor"]
    if not factors:
        factors = [
            v
            for v in design.data_vars
            if design[v].dims == ("run",) and _is_number_dtype(design[v].dtype)
        ]
    if not factors:
        raise param_error(
            "design", where,
            "a Dataset with factor variables (attrs role='factor', or 1-D numeric variables "
            "along 'run')", f"variables {list(design.data_vars)}", described=True,
        )
    for f in factors:
        var = design[f]
        if var.dims != ("run",) or not _is_number_dtype(var.dtype):
            raise param_error(
                "design", where, f"a Dataset whose factor {f!r} is a 1-D numeric variable along "
                "'run'", f"dims {var.dims} and dtype {var.dtype}", described=True,
            )
    values = np.column_stack([design[f].values.astype(float) for f in factors])
    bad = ~np.isfinite(values)
    if bad.any():
        i, j = np.argwhere(bad)[0]
        raise param_error(
            "design", where, "a Dataset with finite factor values",
            f"{values[i, j]} for factor {factors[j]!r} at run position {int(i)}",
            described=True,
        )
    if "run" in design.coords:
        run = design["run"].values
        if run.dtype.kind in "iu":
            labels = [int(x) for x in run]
        elif run.dtype.kind == "f" and np.all(np.isfinite(run)) and np.all(run == np.round(run)):
            labels = [int(x) for x in run]
        else:
            raise param_error(
                "design", where, "a Dataset whose 'run' coordinate holds integer labels (or none)",
                run[:5].tolist(),
            )
        if min(labels) < 0 or len(set(labels)) != len(labels):
            raise param_error(
                "design", where,
                "a Dataset with unique non-negative 'run' labels (relabel with "
                "design.assign_coords(run=numpy.arange(1, n + 1)))",
                labels[:10] if len(labels) > 10 else labels,
            )
    else:
        labels = list(range(n))
    return DesignPoints(tuple(factors), tuple(labels), values)


def fingerprint(points: DesignPoints, seed: int, extra: Mapping[str, Any] | None = None) -> str:
    """SHA-256 (first 16 hex digits) of the factor names, values, run labels, seed and extra.

    Factor values are rounded to 12 significant digits and names sorted, so a
    design rebuilt from a CSV or with its variables in another order has the
    same fingerprint. ``extra`` (JSON-safe, see :func:`json_safe`) is what
    else identifies the campaign (e.g. the simulation backend); an empty or
    None ``extra`` leaves the fingerprint of the design and seed alone.
    """
    payload = points.fingerprint_payload(seed)
    payload["factors"] = dict(sorted(payload["factors"].items()))
    if extra:
        payload["extra"] = json_safe(dict(extra))
    text = json.dumps(payload, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- attrs


def nc_attr(value: Any) -> Any:
    """``value`` as something netCDF accepts as an attribute, or None to drop it.

    Booleans become 0/1, numeric sequences arrays, anything else JSON text.
    """
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_)):
        return int(value)
    if isinstance(value, (str, bytes)):
        return value if isinstance(value, str) else value.decode(errors="replace")
    if isinstance(value, (Number, np.number)):
        return value
    if isinstance(value, (list, tuple, np.ndarray)):
        arr = np.asarray(value)
        if arr.dtype.kind == "b":
            return arr.astype("i1").ravel()
        if arr.dtype.kind in "iuf":
            return arr.ravel()
        if arr.dtype.kind == "U" and arr.size == 1:
            return str(arr.ravel()[0])
    return json.dumps(json_safe(value), sort_keys=True)


def nc_attrs(attrs: Mapping[str, Any]) -> dict[str, Any]:
    out = {}
    for k, v in attrs.items():
        v = nc_attr(v)
        if v is not None:
            out[str(k)] = v
    return out


def json_safe(value: Any) -> Any:
    """``value`` with numpy types and containers turned into JSON types."""
    if isinstance(value, Mapping):
        return {str(k): json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return [json_safe(v) for v in value.tolist()]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        v = float(value)
        return v if math.isfinite(v) else repr(v)
    if value is None or isinstance(value, str):
        return value
    return str(value)


def same_attr(a: Any, b: Any) -> bool:
    """Whether two JSON-safe attr values are the same: numbers within a relative 1e-9 (as
    the design's factor values are compared), containers element by element, the rest
    equal. A float rebuilt on another machine or library version may differ in its last
    digits; that does not make another campaign."""
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    if isinstance(a, (int, float)) and isinstance(b, (int, float)):
        return a == b or math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same_attr(x, y) for x, y in zip(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(same_attr(a[k], b[k]) for k in a)
    return a == b


def attr_differences(recorded: Mapping[str, Any], given: Mapping[str, Any]) -> list[str]:
    """The keys whose values differ (:func:`same_attr`) between the recorded attrs and
    ``given`` (made JSON-safe), sorted; a key missing on one side differs."""
    given = json_safe(dict(given))
    return sorted(k for k in set(recorded) | set(given)
                  if k not in recorded or k not in given or not same_attr(recorded[k], given[k]))


def _clean(ds: xr.Dataset) -> xr.Dataset:
    """A copy with netCDF-safe attrs and no inherited encodings."""
    ds = ds.copy()
    ds.attrs = nc_attrs(ds.attrs)
    for var in ds.variables.values():
        var.attrs = nc_attrs(var.attrs)
        var.encoding = {}
    return ds


# --------------------------------------------------------------------------- files


def run_path(folder: Path, label: int) -> Path:
    return folder / f"run_{label:05d}.nc"


def _tmp_path(path: Path) -> Path:
    return path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}{_TMP_SUFFIX}")


def _fsync_replace(tmp: Path, path: Path) -> None:
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def atomic_netcdf(ds: xr.Dataset, path: str | os.PathLike) -> None:
    """Write ``ds`` to the netCDF file ``path`` atomically.

    The Dataset is written to a temporary file in the same folder (a name that starts with
    ``.`` and ends with ``.tmp``), flushed to disk and renamed onto ``path`` with
    :func:`os.replace`: a reader sees the old file or the complete new one, never a partial
    one. The temporary file is removed if the write fails. The folder must exist, and the
    attrs must be netCDF-safe already.
    """
    path = Path(path)
    tmp = _tmp_path(path)
    try:
        ds.to_netcdf(tmp)
        _fsync_replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def atomic_text(text: str, path: Path) -> None:
    tmp = _tmp_path(path)
    try:
        tmp.write_text(text, encoding="utf-8")
        _fsync_replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Delete temporary files a killed writer left (one process per folder at a time)."""
    stale = [p for p in folder.iterdir() if p.name.startswith(".") and p.name.endswith(_TMP_SUFFIX)]
    for p in stale:
        try:
            p.unlink()
        except FileNotFoundError:
            pass
    return stale


def run_files(folder: Path) -> dict[int, Path]:
    """Run label -> path of every finished run file in ``folder``."""
    out = {}
    for p in folder.iterdir():
        m = _RUN_FILE.match(p.name)
        if m:
            out[int(m.group(1))] = p
    return out


def read_manifest(folder: Path) -> dict[str, Any] | None:
    path = folder / MANIFEST
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise CampaignError(
            f"The campaign manifest {path} cannot be read ({type(exc).__name__}: {exc}). "
            "Restore it, or move the folder aside and start the campaign in a new one."
        ) from exc


def write_manifest(folder: Path, points: DesignPoints, seed: int, fp: str,
                   attrs: Mapping[str, Any], package_version: str,
                   extra: Mapping[str, Any] | None = None) -> None:
    """Write ``campaign.json``: what the campaign is (fingerprint and its parts) and its attrs.

    A manifest without the key ``fingerprint_extra`` (written by an older version) reads
    as one whose extra is not known.
    """
    manifest = {
        "schema_version": CAMPAIGN_SCHEMA,
        "fingerprint": fp,
        "package_version": package_version,
        **points.fingerprint_payload(seed),
        "fingerprint_extra": json_safe(dict(extra or {})),
        "attrs": json_safe(dict(attrs)),
    }
    atomic_text(json.dumps(manifest, indent=1, sort_keys=False) + "\n", folder / MANIFEST)


def manifest_differences(manifest: Mapping[str, Any], points: DesignPoints, seed: int) -> list[str]:
    """What differs between a stored manifest and a design + seed, in words."""
    payload = points.fingerprint_payload(seed)
    stored_factors = manifest.get("factors", {})
    diffs = []
    if sorted(stored_factors) != sorted(payload["factors"]):
        diffs.append(
            f"factors: the folder has {sorted(stored_factors)}, the design has "
            f"{sorted(payload['factors'])}"
        )
    stored_runs = list(manifest.get("runs", []))
    if stored_runs != payload["runs"]:
        if len(stored_runs) != len(payload["runs"]):
            diffs.append(
                f"runs: the folder has {len(stored_runs)}, the design has {len(payload['runs'])}"
            )
        else:
            first = next(i for i, (a, b) in enumerate(zip(stored_runs, payload["runs"])) if a != b)
            diffs.append(
                f"run labels: position {first} is run {stored_runs[first]} in the folder and "
                f"run {payload['runs'][first]} in the design"
            )
    if not diffs:
        shown = 0
        for f, new in payload["factors"].items():
            for label, a, b in zip(payload["runs"], stored_factors[f], new):
                if not math.isclose(a, b, rel_tol=1e-9, abs_tol=1e-12):
                    if shown < 3:
                        diffs.append(f"run {label}: {f!r} is {a!r} in the folder and {b!r} in the design")
                    shown += 1
        if shown > 3:
            diffs.append(f"and {shown - 3} more factor values")
    if manifest.get("seed") != payload["seed"]:
        diffs.append(f"base seed: {manifest.get('seed')!r} in the folder, {seed!r} in this call")
    return diffs


def read_run(path: Path) -> xr.Dataset | None:
    """Load a run file, or None (with a warning) if it cannot be read."""
    try:
        return xr.load_dataset(path)
    except Exception as exc:  # a damaged file: say so and evaluate the run again
        warnings.warn(
            f"The run file {path} cannot be read ({type(exc).__name__}: {exc}); the run is "
            "treated as not done and will be evaluated again.",
            stacklevel=3,
        )
        return None


def check_run(ds: xr.Dataset, path: Path, points: DesignPoints, i: int, fp: str) -> None:
    """Refuse a run file that does not belong to design row ``i`` of campaign ``fp``."""
    stored = ds.attrs.get("campaign_fingerprint")
    if stored != fp:
        raise CampaignError(
            f"The run file {path} belongs to another campaign (fingerprint {stored!r}; the "
            f"campaign in {path.parent} is {fp!r}). Remove it or use a new results folder; "
            "run_campaign never mixes campaigns."
        )
    for f, v in points.point(i).items():
        if f not in ds.variables or not math.isclose(
            float(ds[f].values), v, rel_tol=1e-9, abs_tol=1e-12
        ):
            got = float(ds[f].values) if f in ds.variables else "absent"
            raise CampaignError(
                f"The run file {path} holds {f!r} = {got!r}, but run {points.labels[i]} of the "
                f"design has {v!r}. Remove the file or use a new results folder."
            )


def run_dataset(points: DesignPoints, i: int, factor_attrs: Mapping[str, Mapping[str, Any]],
                responses: xr.Dataset | None, info: Mapping[str, Any],
                evaluate_attrs: Mapping[str, Any], fp: str) -> xr.Dataset:
    """The Dataset of one run file: factor values, responses, and attrs."""
    ds = xr.Dataset() if responses is None else responses.copy()
    ds.attrs = {}
    for f, v in points.point(i).items():
        ds[f] = xr.Variable((), v, dict(factor_attrs[f]))
    ds = ds[list(points.factors) + [v for v in ds.data_vars if v not in points.factors]]
    attrs: dict[str, Any] = {}
    for k, v in evaluate_attrs.items():
        attrs[f"evaluate_{k}" if k in RUN_ATTRS else k] = v
    attrs.update(
        {
            "schema_version": RUN_SCHEMA,
            "run": int(points.labels[i]),
            "campaign_fingerprint": fp,
            **info,
        }
    )
    ds.attrs = attrs
    return _clean(ds)


# --------------------------------------------------------------------------- combined


def _fill_for(dtype: np.dtype) -> tuple[np.dtype, Any]:
    if dtype.kind in "fc":
        return dtype, np.nan
    if dtype.kind in "iub":
        return np.dtype(float), np.nan
    if dtype.kind in "Mm":
        return dtype, np.datetime64("NaT") if dtype.kind == "M" else np.timedelta64("NaT")
    return np.dtype(object), ""


def _stack(name: str, arrays: Sequence[np.ndarray | None], dims: tuple[str, ...],
           sizes: Mapping[str, int]) -> np.ndarray:
    """Stack per-run arrays along a new first axis, padding to ``sizes``."""
    present = [a for a in arrays if a is not None]
    if all(a.dtype.kind in "iufcb" for a in present):
        dtype = np.result_type(*[a.dtype for a in present])
    elif all(a.dtype.kind in "Mm" for a in present) and len({a.dtype for a in present}) == 1:
        dtype = present[0].dtype
    else:
        dtype = np.dtype(object)
    shape = (len(arrays),) + tuple(sizes[d] for d in dims)
    padded = any(a is None or a.shape != shape[1:] for a in arrays)
    if padded or dtype.kind == "O":
        dtype, fill = _fill_for(dtype)
        out = np.full(shape, fill, dtype=dtype)
    else:
        out = np.empty(shape, dtype=dtype)
    for k, a in enumerate(arrays):
        if a is not None:
            if dtype.kind == "O":
                a = np.vectorize(str, otypes=[object])(a) if a.size else a.astype(object)
            out[(k,) + tuple(slice(0, s) for s in a.shape)] = a
    if dtype.kind == "O":
        out = out.astype(str)
    return out


def _is_prefix(short: np.ndarray, long: np.ndarray) -> bool:
    return short.shape[0] <= long.shape[0] and bool(np.all(long[: short.shape[0]] == short))


def assemble(design: xr.Dataset, points: DesignPoints, runs: Sequence[xr.Dataset | None],
             seed: int, fp: str, caller_attrs: Mapping[str, Any], package_version: str,
             extra: Mapping[str, Any] | None = None) -> xr.Dataset:
    """Merge the design with every run's responses along ``run``.

    ``runs[i]`` is the loaded run file of design row ``i``, or None if it has
    none yet (status ``'missing'``). A non-empty ``extra`` (the fingerprint
    extra) is kept as the JSON text attr ``fingerprint_extra``.
    """
    factors = set(points.factors)
    n = len(runs)
    resp = [None if r is None else r.drop_vars([f for f in points.factors if f in r.variables])
            for r in runs]

    # Dimensions of the responses: padded length, and a coordinate if the runs agree on one.
    dim_sizes: dict[str, int] = {}
    dim_coords: dict[str, list[xr.DataArray | None]] = {}
    for k, r in enumerate(resp):
        if r is None:
            continue
        for d, size in r.sizes.items():
            dim_sizes[d] = max(dim_sizes.get(d, 0), size)
            dim_coords.setdefault(d, [None] * n)[k] = r[d] if d in r.indexes else None
    index_coords: dict[str, xr.Variable] = {}
    value_coords: dict[str, xr.Variable] = {}
    for d, coords in dim_coords.items():
        present = [c for c in coords if c is not None]
        if not present:
            continue
        longest = max(present, key=lambda c: c.size)
        if all(_is_prefix(c.values, longest.values) for c in present) and longest.size == dim_sizes[d]:
            index_coords[d] = xr.Variable((d,), longest.values, dict(longest.attrs))
        else:
            # Runs have their own grid along d (e.g. outflow times): positional index,
            # each run's coordinate kept as the 2-D coordinate '<d>_values'.
            data = _stack(d, [None if c is None else c.values for c in coords], (d,), dim_sizes)
            value_coords[f"{d}_values"] = xr.Variable(("run", d), data, dict(longest.attrs))

    # Response variables (data variables and non-index coordinates of the run files).
    names: dict[str, bool] = {}  # name -> is a coordinate
    for r in resp:
        if r is None:
            continue
        for v in r.data_vars:
            names.setdefault(v, False)
        for c in r.coords:
            if c not in r.dims:
                names.setdefault(c, True)
    out = design.copy()
    out.attrs = {}
    variables: dict[str, xr.Variable] = {}
    coord_names = set(value_coords)
    for v, is_coord in names.items():
        k0 = next(k for k, r in enumerate(resp) if r is not None and v in r.variables)
        first = resp[k0][v]
        dims = first.dims
        arrays = []
        for k, r in enumerate(resp):
            if r is None or v not in r.variables:
                arrays.append(None)
            elif r[v].dims != dims:
                warnings.warn(
                    f"Response {v!r} has dims {dims} in run {points.labels[k0]} but "
                    f"{r[v].dims} in run {points.labels[k]}; that run's value is left out "
                    "(NaN) of the combined Dataset and kept in its run file.",
                    stacklevel=3,
                )
                arrays.append(None)
            else:
                arrays.append(r[v].values)
        attrs = dict(first.attrs)
        if not is_coord:
            attrs.setdefault("role", "response")
        else:
            coord_names.add(v)
        variables[v] = xr.Variable(("run",) + dims, _stack(v, arrays, dims, dim_sizes), attrs)
    replaced = [v for v in variables if v in out.variables and v not in factors]
    if replaced:
        warnings.warn(
            f"The design variable(s) {replaced} are replaced by the responses of the same name.",
            stacklevel=3,
        )

    # Per-run information, from the run files' attrs.
    def info(key: str, default: Any) -> list[Any]:
        return [default if r is None else r.attrs.get(key, default) for r in runs]

    status = [MISSING if r is None else str(r.attrs.get("status", OK)) for r in runs]
    per_run = {
        "status": (np.array(status, dtype=str), {"long_name": "run status ('ok', 'failed', "
                                                  "'missing' or a non-response status of evaluate)"}),
        "status_reason": (np.array([str(x) for x in info("status_reason", "")], dtype=str),
                          {"long_name": "why the run has its status"}),
        "error": (np.array([str(x) for x in info("error", "")], dtype=str),
                  {"long_name": "exception and traceback of a failed run ('' if none)"}),
        "failure": (np.array([str(x) for x in info("failure", "")], dtype=str),
                    {"long_name": "what a failed run failed on: 'evaluate' or 'environment' "
                                  "(its worker died, the executor broke); '' if it did not "
                                  "fail"}),
        "wall_time_s": (np.array([float(x) for x in info("wall_time_s", np.nan)]),
                        {"units": "s", "long_name": "wall-clock time of evaluate"}),
        "seed": (np.array([int(seed) + int(lab) for lab in points.labels], dtype=np.int64),
                 {"long_name": "seed given to evaluate (base seed + run label)"}),
        "package_version": (np.array([str(x) for x in info("package_version", "")], dtype=str),
                            {"long_name": "graincal version that made the run"}),
    }
    taken = set(out.variables) | set(variables) | set(dim_sizes) | set(per_run) | set(value_coords)
    extra_keys: dict[str, None] = {}
    for r in runs:
        if r is not None:
            for k in r.attrs:
                if k not in RUN_ATTRS:
                    extra_keys.setdefault(k, None)
    for k in extra_keys:
        vals = [None if r is None else r.attrs.get(k) for r in runs]
        present = [x for x in vals if x is not None]
        if all(isinstance(x, (Number, np.number)) and not isinstance(x, np.ndarray) for x in present):
            data = np.array([np.nan if x is None else float(x) for x in vals])
        else:
            data = np.array(["" if x is None else (str(x.tolist()) if isinstance(x, np.ndarray)
                                                  else str(x)) for x in vals], dtype=str)
        name = f"attr_{k}" if k in taken else k
        per_run[name] = (data, {"long_name": f"attr {k!r} of the evaluate result"})
    for name, (data, attrs) in per_run.items():
        variables[name] = xr.Variable(("run",), data, {"role": "run_info", **attrs})

    # A design that is itself a campaign result brings these variables along: replace them.
    out = out.drop_vars([v for v in list(variables) + list(value_coords)
                         if v in out.variables and v not in factors and v not in out.dims])
    out = out.assign_coords({d: v for d, v in index_coords.items()})
    for name, var in variables.items():
        out[name] = var
    out = out.assign_coords(value_coords)
    out = out.set_coords([c for c in coord_names if c in out.data_vars])

    n_ok = status.count(OK)
    n_failed = status.count(FAILED)
    n_missing = status.count(MISSING)
    missing = [lab for lab, s in zip(points.labels, status) if s == MISSING]
    attrs = dict(nc_attrs(design.attrs))
    if "schema_version" in attrs:
        attrs["design_schema_version"] = attrs.pop("schema_version")
    attrs.update(nc_attrs(caller_attrs))
    attrs.update(
        {
            "schema_version": CAMPAIGN_SCHEMA,
            "package_version": package_version,
            "campaign_fingerprint": fp,
            "seed": int(seed),
            "n_runs": n,
            "n_ok": n_ok,
            "n_failed": n_failed,
            "n_other": n - n_ok - n_failed - n_missing,
            "n_missing": n_missing,
            "missing_runs": np.array(missing, dtype=np.int64),
        }
    )
    if extra:
        attrs["fingerprint_extra"] = json.dumps(json_safe(dict(extra)), sort_keys=True)
    out.attrs = attrs
    return out


def clean_design(design: xr.Dataset) -> xr.Dataset:
    """The design with netCDF-safe attrs (what design.nc and the combined Dataset hold)."""
    return _clean(design)
