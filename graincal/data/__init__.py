"""Embedded default data: the reference maize study (Xianyu-335, samples 1-3).

The CSV files beside this module are the paper's tables, copied verbatim from
the study (comment lines start with ``#``). The loaders return xarray Datasets
with ``units`` on every variable and refuse files with missing or impossible
values, so a broken edit of a table cannot give a silent wrong number.

Reference: the paper of ``README.md`` ("A Calibration Method for Contact
Parameters of Maize Kernels Based on the Discrete Element Method", 2022).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib.resources import files
from typing import TYPE_CHECKING, Any, Iterable

import numpy as np
import pandas as pd
import xarray as xr

import doe

from ..parameters import CONTACT_TABLE, ContactParameter

if TYPE_CHECKING:  # pragma: no cover
    from particles.materials import MaterialProperties

__all__ = [
    "CONTACT_PARAMETERS",
    "RESPONSES",
    "TABLES",
    "contact_factor",
    "data_path",
    "read_table_csv",
    "PARTICLE_DENSITY_SAMPLE2",
    "RIG_FACTORS",
    "RIG_DEFAULT_PRESET",
    "RIG_FILE",
    "base_preset",
    "load_table",
    "maize_sample",
    "paper_rig",
    "paper_rsm_design",
    "paper_screening_design",
    "rig_file",
    "rig_preset",
]


#: The paper's contact-parameter symbols and the parameters (physics names, units,
#: bounds) they stand for (:data:`graincal.parameters.CONTACT_TABLE`).
CONTACT_PARAMETERS: dict[str, ContactParameter] = {p.symbol: p for p in CONTACT_TABLE}

#: The funnel-test responses: physics name, units, symbol.
RESPONSES: dict[str, tuple[str, str, str]] = {
    "aor_deg": ("angle_of_repose", "deg", "AoR"),
    "discharge_ms": ("discharge_time", "ms", "t_d"),
}


def contact_factor(symbol: str, low: float, high: float) -> doe.Factor:
    """A :class:`doe.Factor` for one of the paper's contact parameters.

    Parameters
    ----------
    symbol : str
        ``"pps"``, ``"ppd"``, ``"CP"``, ``"pbs"``, ``"pbd"`` or ``"CB"``.
    low, high : float
        Coded -1 and +1 levels [-].
    """
    if symbol not in CONTACT_PARAMETERS:
        raise KeyError(
            f"No contact parameter has the symbol {symbol!r}. Available: "
            + ", ".join(f"{k} ({p.description})" for k, p in CONTACT_PARAMETERS.items())
        )
    p = CONTACT_PARAMETERS[symbol]
    return doe.Factor(p.name, low, high, units=p.units, symbol=symbol, limits=p.bounds)


@dataclass(frozen=True)
class _Table:
    file: str
    dims: tuple[str, ...]
    # CSV column -> (variable name, units); `positive` names variables that must be > 0
    columns: dict[str, tuple[str, str]]
    positive: tuple[str, ...] = ()


TABLES: dict[str, _Table] = {
    "samples": _Table(
        "samples.csv",
        ("sample",),
        {
            "moisture_wb_pct_mean": ("moisture_content", "%"),
            "moisture_wb_pct_std": ("moisture_content_std", "%"),
            "bulk_density_g_per_L_mean": ("bulk_density", "kg/m^3"),
            "bulk_density_g_per_L_std": ("bulk_density_std", "kg/m^3"),
            "youngs_modulus_MPa_table3": ("youngs_modulus", "MPa"),
            "poisson": ("poisson_ratio", "1"),
        },
        positive=("moisture_content", "bulk_density", "youngs_modulus", "poisson_ratio"),
    ),
    "kernel_geometry": _Table(
        "kernel_geometry.csv", ("quantity",), {"mean": ("mean", ""), "std": ("std", "")},
        positive=("mean", "std"),
    ),
    "wall_material": _Table(
        "wall_material.csv",
        ("material",),
        {
            "density_kg_per_m3": ("density", "kg/m^3"),
            "youngs_modulus_MPa": ("youngs_modulus", "MPa"),
            "poisson": ("poisson_ratio", "1"),
        },
        positive=("density", "youngs_modulus", "poisson_ratio"),
    ),
    "table1": _Table(
        "table1_drop_experiment.csv",
        ("contact", "sample"),
        {"avg_bin_mean": ("average_bin_number", "1"), "avg_bin_std": ("average_bin_number_std", "1")},
        positive=("average_bin_number", "average_bin_number_std"),
    ),
    "table2": _Table(
        "table2_funnel_experiment.csv",
        ("sample",),
        {
            "mass_kg": ("mass", "kg"),
            "aor_deg_mean": ("angle_of_repose", "deg"),
            "aor_deg_std": ("angle_of_repose_std", "deg"),
            "discharge_ms_mean": ("discharge_time", "ms"),
            "discharge_ms_std": ("discharge_time_std", "ms"),
        },
        positive=("mass", "angle_of_repose", "angle_of_repose_std", "discharge_time",
                  "discharge_time_std"),
    ),
    "table5": _Table(
        "table5_restitution.csv",
        ("sample",),
        {
            "A_PB": ("average_bin_number_pw", "1"),
            "C_B": ("restitution_pw", "1"),
            "A_PP": ("average_bin_number_pp", "1"),
            "C_P": ("restitution_pp", "1"),
        },
        positive=("restitution_pw", "restitution_pp"),
    ),
    "table10": _Table(
        "table10_solutions.csv",
        ("sample",),
        {
            "target_aor_deg": ("angle_of_repose", "deg"),
            "target_discharge_ms": ("discharge_time", "ms"),
            "ppd": ("dynamic_friction_pp", "1"),
            "pbd": ("dynamic_friction_pw", "1"),
            "desirability": ("desirability", "1"),
        },
    ),
}

def data_path(file: str):
    """The packaged file ``file`` of ``graincal/data`` (a table, the rig, a campaign)."""
    return files(__name__).joinpath(file)


def read_table_csv(file: str) -> pd.DataFrame:
    """One embedded CSV of ``graincal/data`` as read, ``#`` comment lines skipped (no checks)."""
    with data_path(file).open("r", encoding="utf-8") as fh:
        return pd.read_csv(fh, comment="#", skipinitialspace=True)


def _check_finite(ds: xr.Dataset, where: str, positive: Iterable[str]) -> None:
    for v in ds.data_vars:
        if ds[v].dtype.kind not in "fiu":
            raise ValueError(f"Column {v!r} of {where} is not numeric: {ds[v].values.tolist()!r}")
        bad = ~np.isfinite(ds[v].values)
        if bad.any():
            raise ValueError(
                f"{where}: variable {v!r} has missing or non-finite values at "
                f"{[tuple(ix) for ix in np.argwhere(bad)]} (positions along {ds[v].dims})."
            )
    for v in positive:
        if v in ds and (ds[v].values <= 0).any():
            raise ValueError(
                f"{where}: variable {v!r} must be > 0 (a mass, density, modulus, mean or std). "
                f"Got {ds[v].values.tolist()!r}."
            )


def load_table(name: str) -> xr.Dataset:
    """Load one embedded table as a Dataset with units.

    Parameters
    ----------
    name : str
        One of :data:`TABLES` (``"samples"``, ``"table1"``, ``"table2"``,
        ``"table5"``, ``"table10"``, ``"kernel_geometry"``, ``"wall_material"``).
        The design tables 6 and 8 are loaded by :func:`paper_screening_design`
        and :func:`paper_rsm_design`.

    Returns
    -------
    xarray.Dataset
        Dimensions from the table's index columns (``sample``, ``contact``);
        every variable has ``attrs["units"]``. Densities are in kg/m^3
        (1 g/L = 1 kg/m^3).
    """
    if name not in TABLES:
        raise KeyError(f"No embedded table is named {name!r}. Available: {sorted(TABLES)}")
    t = TABLES[name]
    df = read_table_csv(t.file)
    missing = [c for c in (*t.dims, *t.columns) if c not in df.columns]
    if missing:
        raise ValueError(f"Embedded table {t.file} lacks columns {missing}.")
    ds = df.set_index(list(t.dims))[list(t.columns)].to_xarray()
    ds = ds.rename({c: v for c, (v, _) in t.columns.items()})
    for c, (v, u) in t.columns.items():
        ds[v].attrs["units"] = u
    if name == "kernel_geometry":
        ds["unit"] = ("quantity", df["unit"].to_numpy())
    _check_finite(ds.drop_vars("unit", errors="ignore"), t.file, t.positive)
    ds.attrs.update({"source": t.file, "title": _title(t.file)})
    return ds


def _title(file: str) -> str:
    with data_path(file).open("r", encoding="utf-8") as fh:
        first = fh.readline().strip()
    return first.lstrip("# ").strip() if first.startswith("#") else file


def _paper_factors(symbols: Iterable[str]) -> dict[str, doe.Factor]:
    levels = read_table_csv("table4_factor_levels.csv").set_index("level")
    return {s: contact_factor(s, float(levels.loc[-1, s]), float(levels.loc[1, s])) for s in symbols}


def paper_screening_design() -> xr.Dataset:
    """Table 6: the paper's 16-run two-level design of six contact parameters.

    Factor bounds are Table 4's levels; the responses ``angle_of_repose``
    [deg] and ``discharge_time`` [ms] were simulated by the paper in Rocky
    DEM for sample 2.
    """
    symbols = [p.symbol for p in CONTACT_TABLE]
    df = read_table_csv("table6_screening.csv").rename(
        columns={k: v[0] for k, v in RESPONSES.items()})
    ds = doe.from_table(
        df,
        _paper_factors(symbols),
        responses={v[0]: v[1] for v in RESPONSES.values()},
        design="fractional_factorial",
    )
    for v in RESPONSES.values():
        ds[v[0]].attrs.update({"symbol": v[2], "method": "Rocky DEM (paper, Table 6)"})
    ds.attrs.update({"source": "table6_screening.csv", "sample": 2, "generators": "E=ABC F=BCD"})
    return ds


def paper_rsm_design() -> xr.Dataset:
    """Table 8: the paper's 3x3 response-surface design in ppd and pbd.

    Returns a Dataset with dimension ``run`` for the factors and
    ``(sample, run)`` for the responses ``angle_of_repose`` [deg] and
    ``discharge_time`` [ms]; select one sample with ``ds.sel(sample=2)``.
    The other parameters were fixed by the paper at pps = 0.31, pbs = 0.40
    and the restitutions of Table 5.
    """
    df = read_table_csv("table8_rsm.csv")
    ds = doe.from_table(df, _paper_factors(["ppd", "pbd"]), responses=[], design="full_factorial")
    samples = sorted({int(c[1]) for c in df.columns if c.startswith("s") and c[1].isdigit()})
    ds = ds.assign_coords(sample=("sample", samples))
    for col, (name, units, symbol) in RESPONSES.items():
        values = np.stack([df[f"s{s}_{col}"].to_numpy(dtype=float) for s in samples])
        ds[name] = (("sample", "run"), values, {
            "role": "response", "units": units, "symbol": symbol,
            "method": "Rocky DEM (paper, Table 8)",
        })
    _check_finite(ds, "table8_rsm.csv", ())
    ds.attrs.update({"source": "table8_rsm.csv", "static_friction_pp": 0.31,
                     "static_friction_pw": 0.40})
    return ds


#: Particle density of the sample-2 kernels [kg m-3]: the drop-test inlet of
#: the paper (0.005 kg/s for 23 s, 300 kernels) gives 0.383 g per kernel, over
#: the scanned mean volume 293.52 mm^3 (see README.md in this folder).
PARTICLE_DENSITY_SAMPLE2: float = 0.005 * 23.0 / 300.0 / 293.52e-9


def maize_sample(sample: int, density: str = "particle",
                 youngs_modulus: str = "table3") -> MaterialProperties:
    """Material properties of one of the paper's maize samples (Table 3).

    Parameters
    ----------
    sample : {1, 2, 3}
        Sample number (moisture 10.9, 13.9, 17.2% w.b.).
    density : {"particle", "bulk"}
        ``"particle"`` (default): the kernel's own density, 1306 kg/m^3 for
        every sample (:data:`PARTICLE_DENSITY_SAMPLE2`; moisture's effect on
        it is not known from the paper). ``"bulk"``: Table 3's bulk (packed)
        density of the sample, the value the paper typed into Rocky's
        density field.
    youngs_modulus : {"table3", "eq2"}
        ``"table3"`` (default): Table 3's value; ``"eq2"``: Eq. 2 at the
        table's rounded moisture content with Z = 1 (within 0.5% of Table 3).

    Returns
    -------
    particles.MaterialProperties
        Named ``"maize"``; Poisson's ratio 0.40 (Table 3).
    """
    # imported on first use: the particles package brings trimesh, shapely and networkx
    # (about 0.3 s), which ``import graincal`` and ``graincal --help`` do not need
    from particles.materials import MaterialProperties, youngs_modulus_from_moisture  # noqa: F811

    where = "maize_sample"
    ds = load_table("samples")
    samples = [int(s) for s in ds["sample"].values]
    if isinstance(sample, bool) or sample not in samples:
        raise ValueError(f"The 'sample' parameter of {where} must be one of {samples}. "
                         f"Got {sample!r} instead.")
    if density not in ("particle", "bulk"):
        raise ValueError(f"The 'density' parameter of {where} must be one of "
                         f"['particle', 'bulk']. Got {density!r} instead.")
    if youngs_modulus not in ("table3", "eq2"):
        raise ValueError(f"The 'youngs_modulus' parameter of {where} must be one of "
                         f"['table3', 'eq2']. Got {youngs_modulus!r} instead.")
    row = ds.sel(sample=sample)
    if youngs_modulus == "table3":
        e = float(row["youngs_modulus"]) * 1e6
    else:
        e = youngs_modulus_from_moisture(float(row["moisture_content"]), z=1.0)
    rho = PARTICLE_DENSITY_SAMPLE2 if density == "particle" else float(row["bulk_density"])
    return MaterialProperties(density=rho, youngs_modulus=e,
                              poisson_ratio=float(row["poisson_ratio"]), name="maize")


# ---------------------------------------------------------------- the identified rig
#: Unknown funnel dimensions identified, with the ranges searched: (symbol, low, high, units).
#: The outlet diameter and the cone angle set the discharge time (our pilot,
#: ``benchmarks/rig_sensitivity.py``: 36 -> 42 mm shortened it by 40%, 25 -> 35 deg lengthened
#: it by 28%); the outlet height moved neither response beyond one run's scatter (90-150 mm:
#: 1312-1348 ms), so it stays at 120 mm.
RIG_FACTORS: dict[str, tuple[str, float, float, str]] = {
    "outlet_diameter": ("D0", 0.034, 0.042, "m"),
    "cone_half_angle": ("alpha", 24.0, 36.0, "deg"),
}

#: The file of this folder that stores the rig dimensions identified on the ``quick``
#: preset's model, the rig of every preset without its own (:func:`rig_file`).
RIG_FILE = "rig_paper.csv"
#: The preset whose model identified :data:`RIG_FILE`.
RIG_DEFAULT_PRESET = "quick"

#: The identified dimensions of each rig.
_RIG_DIMS = {"funnel": tuple(RIG_FACTORS), "drop": ("drop_height", "bin_origin")}


def base_preset(preset: Any) -> str | None:
    """The name of the preset whose model ``preset`` (a name or a :class:`graincal.Preset`)
    stands for: its own, or for a variant named ``<preset>+<change>`` (the benchmarks'
    convention) its base preset's; None for None."""
    name = getattr(preset, "name", preset)
    if name is not None and not isinstance(name, str):
        raise ValueError(f"The 'preset' parameter must be a preset name or a graincal.Preset. "
                         f"Got {preset!r} instead.")
    return None if name is None else name.split("+")[0]


def rig_file(preset: Any = None, *, shipped: bool = True) -> str:
    """The file of this folder with the rig dimensions identified on ``preset``'s model
    (a name or a :class:`graincal.Preset`; a variant ``<preset>+<change>`` takes its base
    preset's): ``rig_paper_<preset>.csv``, or :data:`RIG_FILE` for the ``quick`` preset and
    for ``None``. With ``shipped`` a preset whose own file is not shipped gets
    :data:`RIG_FILE` (the rig it runs on); without, the name its own file has or would have
    (where ``identify-rig --store`` writes)."""
    name = base_preset(preset)
    if name in (None, RIG_DEFAULT_PRESET):
        return RIG_FILE
    own = f"rig_paper_{name}.csv"
    if shipped and not data_path(own).is_file():
        return RIG_FILE
    return own


def rig_preset(preset: Any = None) -> str:
    """The preset whose model identified the rig that ``preset`` runs on (:func:`rig_file`):
    ``preset`` itself where its own identification is shipped, else ``"quick"``."""
    return RIG_DEFAULT_PRESET if rig_file(preset) == RIG_FILE else base_preset(preset)


def paper_rig(rig: str = "funnel", preset: Any = None) -> dict[str, float]:
    """The identified dimensions of the paper's ``rig`` (``"funnel"`` or ``"drop"``), as
    ``{FunnelRig or DropRig field: value}`` [m, deg]: those identified on ``preset``'s
    model where they are shipped, else on the ``quick`` preset's (:func:`rig_file`).
    ``maize_setup(rig="paper")`` uses them for its preset (``graincal.identify``
    identifies and writes them)."""
    if rig not in _RIG_DIMS:
        raise ValueError(f"The 'rig' parameter of paper_rig must be one of {list(_RIG_DIMS)}. "
                         f"Got {rig!r} instead.")
    file = rig_file(preset)
    df = read_table_csv(file)
    if not {"rig", "parameter", "value"} <= set(df.columns):
        raise ValueError(f"{file} must have the columns 'rig', 'parameter' and 'value'.")
    out = {}
    for r, name, v in zip(df["rig"], df["parameter"], df["value"]):
        if r not in _RIG_DIMS or name not in _RIG_DIMS[r]:
            raise ValueError(f"{file} names {r!r} {name!r}, which is not an identified "
                             f"dimension ({_RIG_DIMS}).")
        v = float(v)
        if not math.isfinite(v) or (name != "bin_origin" and v <= 0):
            raise ValueError(f"{file}: {r} {name} = {v!r} is not a "
                             f"{'finite' if name == 'bin_origin' else 'positive finite'} "
                             f"number.")
        if r == rig:
            out[name] = v
    missing = [n for n in _RIG_DIMS[rig] if n not in out]
    if missing:
        raise ValueError(f"{file} lacks the {rig} dimensions {missing}.")
    return out
