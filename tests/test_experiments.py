"""The user's drop and funnel experiments: loading, refusal of bad tables, and Eq. 3."""

import math

import numpy as np
import pandas as pd
import pytest
import xarray as xr
from numpy.testing import assert_allclose

from graincal import experiments as ex

DROP_HEADER = "contact,sample,avg_bin_mean,avg_bin_std"
FUNNEL_HEADER = "sample,mass_kg,aor_deg_mean,aor_deg_std,discharge_ms_mean,discharge_ms_std"


def _csv(tmp_path, name, *lines):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


# --------------------------------------------------------------------------- embedded tables


def test_embedded_drop_experiment_is_table1():
    ds = ex.embedded_drop_experiment()
    assert ds.sizes == {"condition": 6}
    assert ds.attrs["test"] == "drop"
    assert ds.attrs["condition_coords"] == "contact sample count"
    assert ds.attrs["title"].startswith("Table 1")
    assert ds["contact"].values.tolist() == ["p-w"] * 3 + ["p-p"] * 3
    assert ds["sample"].values.tolist() == [1, 2, 3, 1, 2, 3]
    assert ds["count"].values.tolist() == [300] * 6  # no count column: the default
    assert ds["repeats"].values.tolist() == [3] * 6
    assert ds["avg_bin_mean"].attrs["units"] == "1"
    assert_allclose(ds["avg_bin_mean"].values, [3.91, 3.80, 3.55, 2.86, 2.75, 2.55], rtol=0, atol=1e-12)
    pp2 = ds.where((ds["contact"] == "p-p") & (ds["sample"] == 2), drop=True)
    assert_allclose(pp2["avg_bin_std"].values, [0.035], rtol=0, atol=1e-12)


def test_embedded_funnel_experiment_is_table2_in_seconds():
    ds = ex.embedded_funnel_experiment()
    assert ds.sizes == {"condition": 3}
    assert ds.attrs["test"] == "funnel"
    assert ds["discharge_s_mean"].attrs["units"] == "s"
    assert ds["discharge_s_std"].attrs["units"] == "s"
    assert ds["aor_deg_mean"].attrs["units"] == "deg"
    assert ds["mass_kg"].attrs["units"] == "kg"
    s2 = ds.where(ds["sample"] == 2, drop=True)
    assert_allclose(s2["discharge_s_mean"].values, [2.382], rtol=1e-12)
    assert_allclose(s2["discharge_s_std"].values, [0.02933], rtol=1e-12)
    assert_allclose(s2["aor_deg_mean"].values, [28.52], rtol=1e-12)
    assert_allclose(ds["mass_kg"].values, [0.45] * 3, rtol=1e-12)
    assert_allclose(ds["discharge_s_mean"].values, [2.320, 2.382, 2.583], rtol=1e-12)


def test_embedded_tables_round_trip_netcdf(tmp_path):
    for ds in (ex.embedded_drop_experiment(), ex.embedded_funnel_experiment()):
        path = tmp_path / f"{ds.attrs['test']}.nc"
        ds.to_netcdf(path)
        with xr.open_dataset(path) as back:
            back = back.load()
        for name in ds.variables:
            assert back[name].values.tolist() == ds[name].values.tolist(), name
            assert back[name].attrs == ds[name].attrs, name
        assert back.attrs == ds.attrs


# --------------------------------------------------------------------------- user tables


def test_user_tables_with_optional_columns_and_text_samples(tmp_path):
    drop = _csv(tmp_path, "drop.csv", "# my wheat", "contact,sample,avg_bin_mean,avg_bin_std,count,repeats",
                "p-w, wheat-A, 4.1, 0.05, 400, 5", "", "# a comment between rows",
                "p-p, wheat-A, 3.2, 0.04, 400, 5")
    ds = ex.load_drop_experiment(drop, samples=["wheat-A", "wheat-B"])
    assert ds["sample"].values.tolist() == ["wheat-A", "wheat-A"]
    assert ds["count"].values.tolist() == [400, 400]
    assert ds["repeats"].values.tolist() == [5, 5]
    assert ds.attrs["title"] == "my wheat"
    assert "drop.csv" in ds.attrs["source"]

    frame = pd.DataFrame({"sample": [1, "new"], "mass_kg": [0.6, 0.9], "aor_deg_mean": [27.0, 31.0],
                          "aor_deg_std": [1.0, 1.1], "discharge_ms_mean": [3100, 4500],
                          "discharge_ms_std": [40.0, 50.0]})
    fd = ex.load_funnel_experiment(frame)
    assert fd["sample"].values.tolist() == ["1", "new"]  # one text label makes every label text
    assert_allclose(fd["discharge_s_mean"].values, [3.1, 4.5], rtol=1e-12)
    assert fd["repeats"].values.tolist() == [3, 3]


def test_samples_given_as_numbers_match_text_in_the_file(tmp_path):
    path = _csv(tmp_path, "d.csv", DROP_HEADER, "p-w,2,3.8,0.03")
    ds = ex.load_drop_experiment(path, samples=["1", "2"])
    assert ds["sample"].values.tolist() == [2]


# --------------------------------------------------------------------------- refusals

BAD_DROP = [
    ("missing column", [("contact,sample,avg_bin_mean",), ()],
     r"must include \['contact', 'sample', 'avg_bin_mean', 'avg_bin_std'\].*\['avg_bin_std'\] missing"),
    ("unknown column", [("contact,sample,avg_bin_mean,avg_bin_std,cout",), ("p-w,1,3.9,0.03,300",)],
     r"unknown column\(s\) \['cout'\]"),
    ("no rows", [(DROP_HEADER,), ()], r"at least one data row"),
    ("nan", [(DROP_HEADER,), ("p-w,1,3.9,0.03", "p-w,2,nan,0.03")],
     r"The 'avg_bin_mean' column of drop experiment '.*bad\.csv' must be a finite number >= 1 .*"
     r"Got nan at row 2 \(line 3\) instead"),
    ("empty cell", [(DROP_HEADER,), ("p-w,1,,0.03",)],
     r"'avg_bin_mean' column .* Got an empty cell at row 1 \(line 2\) instead"),
    ("non-numeric", [(DROP_HEADER,), ("p-w,1,3.9,abc",)],
     r"'avg_bin_std' column .* Got the non-numeric 'abc' at row 1 \(line 2\) instead"),
    ("zero std", [(DROP_HEADER,), ("p-w,1,3.9,0.0",)],
     r"The 'avg_bin_std' column of drop experiment '.*bad\.csv' must be a finite number > 0 "
     r"\(a std of zero would give infinite weight in a fit\)\. Got 0\.0 at row 1 \(line 2\) instead"),
    ("negative std", [(DROP_HEADER,), ("p-w,1,3.9,-0.02",)], r"'avg_bin_std' .* Got -0\.02 at row 1"),
    ("bin below 1", [(DROP_HEADER,), ("p-p,1,0.8,0.03",)],
     r"'avg_bin_mean' .* >= 1 \(bins are numbered from 1\)\. Got 0\.8 at row 1"),
    ("zero count", [(DROP_HEADER + ",count",), ("p-w,1,3.9,0.03,0",)],
     r"'count' column .* must be a whole number >= 1\. Got 0 at row 1"),
    ("fractional count", [(DROP_HEADER + ",count",), ("p-w,1,3.9,0.03,300.5",)],
     r"'count' column .* Got 300\.5 at row 1"),
    ("negative repeats", [(DROP_HEADER + ",repeats",), ("p-w,1,3.9,0.03,-3",)],
     r"'repeats' column .* whole number >= 1\. Got -3 at row 1"),
    ("unknown contact", [(DROP_HEADER,), ("p-w,1,3.9,0.03", "p-x,1,2.9,0.03")],
     r"The 'contact' column .* must be one of 'p-w' .*'p-p' .* Got 'p-x' at row 2 \(line 3\)"),
    ("row longer than header", [(DROP_HEADER,), ("p-w,1,3.9,0.03,9",)],
     r"could not be read as a CSV table with one field per header column"),
    ("row shorter than header", [(DROP_HEADER,), ("p-w,1,3.9",)],
     r"'avg_bin_std' column .* Got an empty cell at row 1 \(line 2\)"),
    ("empty sample", [(DROP_HEADER,), ("p-w,,3.9,0.03",)], r"'sample' column .* Got an empty cell at row 1"),
    ("duplicate", [(DROP_HEADER,), ("p-w,1,3.9,0.03", "p-p,1,2.9,0.03", "p-w,1,3.8,0.03")],
     r"conditions of drop experiment .* must be unique .* Got contact='p-w', sample=1, count=300 "
     r"at both row 1 \(line 2\) and row 3 \(line 4\)"),
]


@pytest.mark.parametrize("case, lines, message", BAD_DROP, ids=[c[0] for c in BAD_DROP])
def test_bad_drop_tables_are_refused(tmp_path, case, lines, message):
    path = _csv(tmp_path, "bad.csv", *lines[0], *lines[1])
    with pytest.raises(ValueError, match=message):
        ex.load_drop_experiment(path)


def test_line_numbers_skip_comments(tmp_path):
    path = _csv(tmp_path, "bad.csv", "# Table", "# second comment", DROP_HEADER, "p-w,1,3.9,0.03",
                "# between", "p-w,2,3.8,0")
    with pytest.raises(ValueError, match=r"Got 0\.0 at row 2 \(line 6\) instead"):
        ex.load_drop_experiment(path)


def test_unknown_sample_lists_the_known_ones(tmp_path):
    path = _csv(tmp_path, "bad.csv", DROP_HEADER, "p-w,1,3.9,0.03", "p-w,4,3.9,0.03")
    with pytest.raises(ValueError, match=r"'sample' column .* must be one of the known samples "
                                         r"\[1, 2, 3\]\. Got 4 at row 2 \(line 3\) instead"):
        ex.load_drop_experiment(path, samples=[1, 2, 3])


BAD_FUNNEL = [
    ("missing columns", [("sample,mass_kg,aor_deg_mean,aor_deg_std",), ("1,0.45,27,1",)],
     r"must include .*\['discharge_ms_mean', 'discharge_ms_std'\] missing"),
    ("zero mass", [(FUNNEL_HEADER,), ("1,0,27.1,0.9,2320,35",)],
     r"The 'mass_kg' column of funnel experiment '.*bad\.csv' must be a finite number > 0\. "
     r"Got 0\.0 at row 1 \(line 2\) instead"),
    ("negative mass", [(FUNNEL_HEADER,), ("1,-0.45,27.1,0.9,2320,35",)], r"'mass_kg' .* Got -0\.45"),
    ("aor of 90", [(FUNNEL_HEADER,), ("1,0.45,90,0.9,2320,35",)],
     r"'aor_deg_mean' .* in the range \(0, 90\) deg\. Got 90\.0 at row 1"),
    ("aor of 0", [(FUNNEL_HEADER,), ("1,0.45,0,0.9,2320,35",)], r"'aor_deg_mean' .* Got 0\.0"),
    ("zero aor std", [(FUNNEL_HEADER,), ("1,0.45,27,0,2320,35",)], r"'aor_deg_std' .* std of zero"),
    ("zero time std", [(FUNNEL_HEADER,), ("1,0.45,27,1,2320,0",)], r"'discharge_ms_std' .* Got 0\.0"),
    ("negative time", [(FUNNEL_HEADER,), ("1,0.45,27,1,-2320,30",)], r"'discharge_ms_mean' .* Got -2320\.0"),
    ("inf", [(FUNNEL_HEADER,), ("1,0.45,27,1,inf,30",)], r"'discharge_ms_mean' .* finite .* Got inf"),
    ("duplicate", [(FUNNEL_HEADER,), ("2,0.45,27,1,2320,30", "2,0.45,28,1,2330,30")],
     r"must be unique .* Got sample=2, mass_kg=0\.45 at both row 1 \(line 2\) and row 2 \(line 3\)"),
]


@pytest.mark.parametrize("case, lines, message", BAD_FUNNEL, ids=[c[0] for c in BAD_FUNNEL])
def test_bad_funnel_tables_are_refused(tmp_path, case, lines, message):
    path = _csv(tmp_path, "bad.csv", *lines[0], *lines[1])
    with pytest.raises(ValueError, match=message):
        ex.load_funnel_experiment(path)


def test_bad_dataframe_names_the_index_row():
    frame = pd.DataFrame({"sample": [1, 2], "mass_kg": [0.45, 0.45], "aor_deg_mean": [27.0, 28.0],
                          "aor_deg_std": [1.0, np.nan], "discharge_ms_mean": [2320, 2382],
                          "discharge_ms_std": [35.5, 29.3]}, index=["a", "b"])
    with pytest.raises(ValueError, match=r"'aor_deg_std' column of funnel experiment given as a "
                                         r"DataFrame .* Got an empty cell at the row with index 'b'"):
        ex.load_funnel_experiment(frame)


def test_same_sample_at_two_masses_is_two_conditions():
    frame = pd.DataFrame({"sample": [2, 2], "mass_kg": [0.6, 0.9], "aor_deg_mean": [28.0, 29.0],
                          "aor_deg_std": [1.0, 1.0], "discharge_ms_mean": [3000, 4400],
                          "discharge_ms_std": [30.0, 40.0]})
    assert ex.load_funnel_experiment(frame).sizes["condition"] == 2


def test_wrong_source_type():
    with pytest.raises(TypeError, match="path to a CSV file or a pandas DataFrame"):
        ex.load_drop_experiment(42)


# --------------------------------------------------------------------------- Eq. 3


def test_relative_error_matches_hand_computation():
    measured = ex.embedded_funnel_experiment()
    sim = pd.DataFrame({"sample": [3, 2, 1], "mass_kg": [0.45] * 3, "discharge_s": [2.6, 2.4, 2.3],
                        "aor_deg": [30.0, 28.52, 27.0]})
    t = ex.relative_error_table(sim, measured)
    assert list(t.columns) == ["sample", "mass_kg", "observable", "units", "measured", "measured_std",
                               "repeats", "simulated", "simulated_std", "relative_error_pct", "z"]
    row = t[(t["sample"] == 2) & (t["observable"] == "discharge_s")].iloc[0]
    # |2.4 - 2.382| / 2.382 * 100 = 0.7557 %
    assert row["relative_error_pct"] == pytest.approx(0.018 / 2.382 * 100, rel=1e-9)
    assert row["relative_error_pct"] == pytest.approx(0.7557, abs=5e-5)
    assert row["units"] == "s"
    assert row["measured"] == pytest.approx(2.382)
    assert math.isnan(row["z"])  # no simulated std
    same = t[(t["sample"] == 2) & (t["observable"] == "aor_deg")].iloc[0]
    assert same["relative_error_pct"] == pytest.approx(0.0, abs=1e-12)
    worst = ex.max_relative_error(t)
    assert worst.name == "max_relative_error_pct"
    assert worst["aor_deg"] == pytest.approx(abs(30.0 - 29.6) / 29.6 * 100, rel=1e-9)  # sample 3
    assert worst["discharge_s"] == pytest.approx(abs(2.3 - 2.32) / 2.32 * 100, rel=1e-9)


def test_z_score_by_hand():
    measured = ex.load_drop_experiment(pd.DataFrame({
        "contact": ["p-w"], "sample": [1], "avg_bin_mean": [4.0], "avg_bin_std": [0.3],
        "count": [400], "repeats": [4]}))
    sim = xr.Dataset({"avg_bin": ("sample", [4.5]), "avg_bin_std": ("sample", [0.2])},
                     coords={"sample": [1], "contact": "p-w", "count": 400})
    row = ex.relative_error_table(sim, measured).iloc[0]
    # sqrt(0.3**2 / 4 + 0.2**2) = sqrt(0.0225 + 0.04) = 0.25, z = 0.5 / 0.25 = 2
    assert row["z"] == pytest.approx(2.0, rel=1e-12)
    assert row["relative_error_pct"] == pytest.approx(12.5, rel=1e-12)
    assert (row["contact"], row["sample"], row["count"]) == ("p-w", 1, 400)


def test_missing_simulated_condition_is_refused():
    measured = ex.embedded_funnel_experiment()
    sim = pd.DataFrame({"sample": [1, 2], "mass_kg": [0.45, 0.45], "aor_deg": [27.0, 28.0]})
    with pytest.raises(ValueError, match=r"Got 0 simulated rows for the measured sample=3, "
                                         r"mass_kg=0\.45 .* Simulate it or drop it"):
        ex.relative_error_table(sim, measured)
    other_mass = sim.assign(mass_kg=[0.6, 0.6])
    with pytest.raises(ValueError, match=r"Got 0 simulated rows for the measured sample=1"):
        ex.relative_error_table(other_mass, measured)


def test_simulated_must_tell_conditions_apart_and_hold_observables():
    measured = ex.embedded_drop_experiment()
    no_contact = pd.DataFrame({"sample": [1, 2, 3], "avg_bin": [3.9, 3.8, 3.5]})
    with pytest.raises(ValueError, match=r"must carry the condition coordinate\(s\) \['contact', 'count'\]"):
        ex.relative_error_table(no_contact, measured)
    wrong_name = pd.DataFrame({"contact": ["p-w"], "sample": [1], "avg_bin_number": [3.9]})
    with pytest.raises(ValueError, match=r"at least one of the observables \['avg_bin'\]"):
        ex.relative_error_table(wrong_name, measured)


def test_simulated_units_must_match():
    measured = ex.embedded_funnel_experiment()
    sim = xr.Dataset({"discharge_s": ("sample", [2320.0, 2382.0, 2583.0], {"units": "ms"})},
                     coords={"sample": [1, 2, 3], "mass_kg": 0.45})
    with pytest.raises(ValueError, match=r"units of the simulated 'discharge_s' must be the measured 's'"):
        ex.relative_error_table(sim, measured)


def test_duplicate_and_nan_simulations_are_refused():
    measured = ex.embedded_funnel_experiment()
    twice = pd.DataFrame({"sample": [1, 1, 2, 3], "aor_deg": [27.0, 27.2, 28.0, 29.0]})
    with pytest.raises(ValueError, match=r"Got 2 simulated rows for the measured sample=1"):
        ex.relative_error_table(twice, measured)
    nan = pd.DataFrame({"sample": [1, 2, 3], "aor_deg": [27.0, np.nan, 29.0]})
    with pytest.raises(ValueError, match=r"simulated 'aor_deg' must be a finite number .* sample=2"):
        ex.relative_error_table(nan, measured)
