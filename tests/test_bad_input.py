"""Bad input to the ``graincal`` command: one clear line on stderr before any simulation.

Every test calls :func:`graincal.cli.main` with its results in ``tmp_path`` while the
simulation entry points are replaced by stand-ins that fail the test when called, and
checks the exit status and that stderr holds one line that names the problem.
"""

import pytest
import xarray as xr

import dem
import doe
import graincal.identify
import graincal.protocol
import graincal.report
import graincal.setup
import graincal.twin
from graincal import preflight
from graincal.cli import main

DROP_HEADER = "contact,sample,avg_bin_mean,avg_bin_std"
FUNNEL_HEADER = "sample,mass_kg,aor_deg_mean,aor_deg_std,discharge_ms_mean,discharge_ms_std"
DROP_ROWS = ("p-w,2,3.80,0.05", "p-p,2,2.75,0.04")
FUNNEL_ROW = "2,0.45,28.5,0.9,2382,29"

SIMULATION_ENTRY_POINTS = [
    (graincal.protocol, "calibrate"), (graincal.protocol, "validate"),
    (graincal.protocol.DropTest, "__call__"), (graincal.protocol.FunnelTest, "__call__"),
    (dem, "run"), (doe, "run_campaign"), (graincal.twin, "build_library"),
    (graincal.identify, "identification_campaign"),
    (graincal.identify, "drop_identification_campaign"),
    (graincal.identify, "rig_check_campaign"), (graincal.report, "write_report"),
]


@pytest.fixture(autouse=True)
def nothing_runs(monkeypatch):
    """Every simulation entry point fails the test if called; the kernel model is a
    sphere, so that a command that gets as far as building its setups does so at once."""
    called = []
    for owner, name in SIMULATION_ENTRY_POINTS:
        def forbidden(*args, _name=f"{getattr(owner, '__name__', owner)}.{name}", **kwargs):
            called.append(_name)
            pytest.fail(f"{_name} was called: a simulation started despite bad input")

        monkeypatch.setattr(owner, name, forbidden)
    monkeypatch.setattr(graincal.setup, "maize_kernel",
                        lambda *args, **kwargs: dem.Sphere(0.004, "maize"))
    yield called
    assert not called


def _csv(tmp_path, name, *lines, encoding="utf-8"):
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding=encoding)
    return str(path)


def _refused(capsys, argv, *expected, code=2):
    """Run ``graincal argv``; check the status and the one stderr line holding ``expected``."""
    rc = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert rc == code, err
    assert len(lines) == 1, err
    assert lines[0].startswith(f"graincal {argv[0]}: ")
    assert "Traceback" not in err
    for text in expected:
        assert text in lines[0], lines[0]
    return lines[0]


# ------------------------------------------------------------------ errors the CLI catches


@pytest.mark.parametrize("error", [
    FileNotFoundError(2, "No such file or directory", "/data/missing.nc"),
    IsADirectoryError(21, "Is a directory", "/data/folder"),
    PermissionError(13, "Permission denied", "/data/locked.nc"),
    NotADirectoryError(20, "Not a directory", "/data/file.csv/x.nc"),
], ids=lambda e: type(e).__name__)
def test_an_os_error_is_one_line_naming_the_path(monkeypatch, capsys, tmp_path, error):
    def raise_it(args):
        raise error

    monkeypatch.setattr("graincal.cli._report", raise_it)
    _refused(capsys, ["report", "--results", str(tmp_path)], f"'{error.filename}'",
             error.strerror)


def test_ctrl_c_in_calibrate_says_rerunning_resumes(monkeypatch, capsys, tmp_path):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr("graincal.cli._calibrate", interrupted)
    _refused(capsys, ["calibrate", "--results", str(tmp_path)], "interrupted",
             "rerun the same command to resume", str(tmp_path), code=130)


def test_ctrl_c_in_a_single_rig_run_is_one_line(monkeypatch, capsys, tmp_path):
    def interrupted(args):
        raise KeyboardInterrupt

    monkeypatch.setattr("graincal.cli._rig", interrupted)
    line = _refused(capsys, ["rig", "drop", "--results", str(tmp_path)], "interrupted",
                    code=130)
    assert "resume" not in line


# ------------------------------------------------------------------ input files


def test_a_missing_drop_file_is_named(capsys, tmp_path):
    missing = str(tmp_path / "nope.csv")
    _refused(capsys, ["calibrate", "--drop", missing, "--results", str(tmp_path)],
             "'--drop' option must name an existing file", repr(missing), "no such file")


def test_a_folder_given_as_the_funnel_file_is_refused(capsys, tmp_path):
    _refused(capsys, ["calibrate", "--funnel", str(tmp_path), "--results", str(tmp_path)],
             "'--funnel' option must name a file", "which is a folder")


def test_a_utf16_drop_csv_is_refused(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", DROP_HEADER, *DROP_ROWS, encoding="utf-16")
    _refused(capsys, ["calibrate", "--drop", path, "--results", str(tmp_path)],
             "--drop", "must be a UTF-8 text CSV file", "UTF-16")


def test_a_semicolon_funnel_csv_is_refused(capsys, tmp_path):
    path = _csv(tmp_path, "funnel.csv", FUNNEL_HEADER.replace(",", ";"),
                FUNNEL_ROW.replace(",", ";"))
    _refused(capsys, ["validate", "--funnel", path, "--results", str(tmp_path)],
             "--funnel", "separated by semicolons", "must be comma-separated")


def test_a_semicolon_csv_with_decimal_commas_is_refused(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", DROP_HEADER.replace(",", ";"), "p-w;2;3,80;0,05")
    _refused(capsys, ["calibrate", "--drop", path, "--results", str(tmp_path)],
             "separated by semicolons")


def test_an_empty_funnel_csv_is_refused(capsys, tmp_path):
    path = _csv(tmp_path, "funnel.csv", "")
    _refused(capsys, ["calibrate", "--funnel", path, "--results", str(tmp_path)],
             "--funnel", "must have a header line and at least one data row",
             "an empty file")


def test_a_drop_csv_missing_a_column_is_refused(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", "contact,sample,avg_bin_mean", "p-w,2,3.8")
    _refused(capsys, ["validate", "--drop", path, "--results", str(tmp_path)],
             "--drop", "['avg_bin_std'] missing")


def test_a_missing_observations_file_is_named(capsys, tmp_path):
    missing = str(tmp_path / "obs.csv")
    _refused(capsys, ["diagnose", "--observations", missing, "--results", str(tmp_path)],
             "'--observations' option must name an existing file", repr(missing))


def test_a_utf16_observations_file_is_refused(capsys, tmp_path):
    path = _csv(tmp_path, "obs.csv", "test,condition,mass_kg,quantity,mean,std,repeats",
                "drop,p-w,,avg_bin,3.8,0.05,3", encoding="utf-16")
    _refused(capsys, ["diagnose", "--observations", path, "--results", str(tmp_path)],
             "'--observations' option must name a UTF-8 text CSV file")


def test_a_library_that_is_not_netcdf_is_refused(capsys, tmp_path):
    lib = _csv(tmp_path, "library.nc", "not a netCDF file")
    _refused(capsys, ["twin", "--library", lib, "--simulate", "--out",
                      str(tmp_path / "twin.csv"), "--results", str(tmp_path)],
             "'--library' option must name an effect library", "could not be read as netCDF")


def test_a_netcdf_file_that_is_not_a_library_is_refused(capsys, tmp_path):
    path = tmp_path / "other.nc"
    xr.Dataset({"x": ("run", [1.0, 2.0])}).to_netcdf(path)
    _refused(capsys, ["twin", "--library", str(path), "--out", str(tmp_path / "twin.csv")],
             "'--library' option must name an effect library", "without the attributes")


def test_a_missing_library_is_named(capsys, tmp_path):
    missing = str(tmp_path / "library.nc")
    _refused(capsys, ["diagnose", "--library", missing, "--results", str(tmp_path)],
             "'--library' option must name an existing file", repr(missing))


# ------------------------------------------------------------------ samples and tables


def test_calibrate_refuses_a_funnel_csv_without_the_sample(capsys, tmp_path):
    path = _csv(tmp_path, "funnel.csv", FUNNEL_HEADER, "1,0.45,27.1,0.9,2320,35")
    _refused(capsys, ["calibrate", "--funnel", path, "--results", str(tmp_path)],
             "(--funnel) must have a row for sample 2", "it has samples [1]")


def test_calibrate_refuses_a_drop_csv_without_a_pp_row(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", DROP_HEADER, DROP_ROWS[0])
    _refused(capsys, ["calibrate", "--drop", path, "--results", str(tmp_path)],
             "(--drop) must have a 'p-p' row for sample 2")


def test_calibrate_refuses_two_pw_rows_of_the_sample(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", DROP_HEADER + ",count", "p-w,2,3.80,0.05,300",
                "p-w,2,3.85,0.05,400", "p-p,2,2.75,0.04,300")
    _refused(capsys, ["calibrate", "--drop", path, "--results", str(tmp_path)],
             "must have one 'p-w' row for sample 2", "Got 2 instead (counts [300, 400])")


def test_calibrate_refuses_a_sample_the_drop_csv_lacks(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", DROP_HEADER, *DROP_ROWS)
    _refused(capsys, ["calibrate", "--drop", path, "--samples", "3", "--results",
                      str(tmp_path)], "'--samples' option must list samples", "Got [3]")


def test_validate_refuses_an_unknown_sample(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", DROP_HEADER, *DROP_ROWS)
    _refused(capsys, ["validate", "--drop", path, "--samples", "3", "--results",
                      str(tmp_path)], "(--drop) must have rows of every sample",
             "none for sample 3", "it has samples [2]")


def test_validate_refuses_a_funnel_mass_too_large_to_simulate(capsys, tmp_path):
    path = _csv(tmp_path, "funnel.csv", FUNNEL_HEADER, "2,45,28.5,0.9,2382,29")
    _refused(capsys, ["validate", "--funnel", path, "--results", str(tmp_path)],
             "'mass_kg' column", "at most 5 kg", "Got [45.0]")


def test_validate_refuses_a_drop_count_too_large_to_simulate(capsys, tmp_path):
    path = _csv(tmp_path, "drop.csv", DROP_HEADER + ",count", "p-w,2,3.8,0.05,300000")
    _refused(capsys, ["validate", "--drop", path, "--results", str(tmp_path)],
             "'count' column", "at most 20000", "300-500 kernels")


def test_validate_needs_every_samples_calibration_before_running_any(capsys, tmp_path):
    path = _csv(tmp_path, "funnel.csv", FUNNEL_HEADER, "1,0.45,27.1,0.9,2320,35",
                FUNNEL_ROW)
    (tmp_path / "maize-1").mkdir()
    _refused(capsys, ["validate", "--funnel", path, "--samples", "1", "2", "--results",
                      str(tmp_path)], "maize-1", "run graincal calibrate")


def test_identify_rig_refuses_a_sample_outside_table8(capsys, tmp_path):
    _refused(capsys, ["identify-rig", "--simulate", "--samples", "4", "--results",
                      str(tmp_path)], "must be a sample of the paper's Table 8", "Got 4")


# ------------------------------------------------------------------ backend and executor


def test_calibrate_refuses_an_unknown_backend(capsys, tmp_path):
    _refused(capsys, ["calibrate", "--backend", "nosuch", "--results", str(tmp_path)],
             "'--backend' option must name a DEM backend", "'lammps'", "'numba'",
             "Got 'nosuch'")


def test_rig_refuses_an_option_the_backend_does_not_take(capsys, tmp_path):
    _refused(capsys, ["rig", "drop", "--backend", "numba:4", "--results", str(tmp_path)],
             "'--backend' option", "'numba:4'", "takes no option")


def test_lammps_that_cannot_run_is_refused_before_the_runs(monkeypatch, capsys, tmp_path):
    monkeypatch.setattr(dem.lammps, "lammps_available",
                        lambda: "the Python package 'lammps' is not installed")
    _refused(capsys, ["identify-rig", "--simulate", "--backend", "lammps:2", "--results",
                      str(tmp_path)], "needs LAMMPS, which cannot run here", "not installed")


def test_a_backend_without_the_presets_laws_is_refused(monkeypatch, capsys, tmp_path):
    class Partial:
        name = "partial"
        laws = {"normal": {"hysteretic_linear_spring"}}

        def run(self, scene, spec):
            pytest.fail("the partial backend ran")

    monkeypatch.setitem(dem.backends._FACTORIES, "partial", Partial)
    monkeypatch.setattr(dem.backends, "_INSTANCES", dict(dem.backends._INSTANCES))
    _refused(capsys, ["calibrate", "--backend", "partial", "--results", str(tmp_path)],
             "implements the normal law 'linear_spring_dashpot'", "'standard' preset")


@pytest.mark.parametrize("spec, expected", [
    ("proceses", "Got 'proceses' instead"),
    ("0", "a worker count must be at least 1"),
    ("-2", "Got '-2' instead"),
    ("dask:", "must give the dask scheduler's address"),
])
def test_a_bad_executor_is_refused(capsys, tmp_path, spec, expected):
    _refused(capsys, ["calibrate", "--executor", spec, "--results", str(tmp_path)],
             "'--executor' option", expected)


def test_a_dask_address_with_no_scheduler_is_one_line(monkeypatch, capsys, tmp_path):
    import distributed

    def no_scheduler(address, *args, **kwargs):
        raise OSError(f"Timed out trying to connect to {address} after 30 s")

    monkeypatch.setattr(distributed, "Client", no_scheduler)
    _refused(capsys, ["twin", "--simulate", "--effect", "rolling_resistance", "--executor",
                      "dask:tcp://127.0.0.1:9", "--out", str(tmp_path / "twin.csv"),
                      "--results", str(tmp_path)],
             "no scheduler answered at that address", "'tcp://127.0.0.1:9'", "Timed out")


# ------------------------------------------------------------------ results folder


def test_results_naming_a_file_is_refused(capsys, tmp_path):
    path = tmp_path / "results"
    path.write_text("")
    _refused(capsys, ["calibrate", "--results", str(path)], "'--results' option must name a "
             "folder", "which is a file")


@pytest.mark.parametrize("argv", [["rig", "funnel"], ["rig", "drop"], ["published"]],
                         ids=["rig funnel", "rig drop", "published"])
def test_an_unwritable_results_folder_is_refused(monkeypatch, capsys, tmp_path, argv):
    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(preflight.tempfile, "mkstemp", denied)
    _refused(capsys, [*argv, "--results", str(tmp_path)],
             "'--results' option must name a folder that results can be written to",
             "Permission denied")


def test_report_of_a_missing_results_folder_is_one_line_and_creates_nothing(capsys, tmp_path):
    missing = tmp_path / "no_such_results"
    _refused(capsys, ["report", "--results", str(missing)], str(missing),
             "No such file or directory")
    assert not missing.exists()


def test_a_campaign_error_is_one_line(monkeypatch, capsys, tmp_path):
    def refused_folder(args):
        raise doe.CampaignError("the folder maize-2/drop_p-w was made by another backend")

    monkeypatch.setattr("graincal.cli._calibrate", refused_folder)
    _refused(capsys, ["calibrate", "--results", str(tmp_path)], "made by another backend")


def test_a_missing_results_folder_is_created_and_left_empty(tmp_path):
    folder = preflight.results_folder(tmp_path / "new" / "results")
    assert folder.is_dir() and not list(folder.iterdir())


def test_twin_out_naming_a_folder_is_refused(capsys, tmp_path):
    _refused(capsys, ["twin", "--out", str(tmp_path)], "'--out' option must name a file",
             "which is a folder")


# ------------------------------------------------------------------ limits


@pytest.mark.parametrize("count, expected", [
    ("0", "must be a whole number of kernels >= 1"),
    ("-5", "Got -5 instead"),
    ("50000", "at most 20000 kernels"),
])
def test_rig_drop_count_must_be_sane(capsys, tmp_path, count, expected):
    line = _refused(capsys, ["rig", "drop", "--count", count, "--results", str(tmp_path)],
                    "'--count' option", expected)
    if count == "50000":
        assert "300-500" in line and "many GB" in line


@pytest.mark.parametrize("mass, expected", [
    ("0", "must be a load in (0, 5] kg"),
    ("-1", "Got -1.0 instead"),
    ("nan", "Got nan instead"),
    ("12", "0.45-0.9 kg"),
])
def test_rig_funnel_mass_must_be_sane(capsys, tmp_path, mass, expected):
    _refused(capsys, ["rig", "funnel", "--mass", mass, "--results", str(tmp_path)],
             "'--mass' option", expected)


def test_rig_options_of_the_other_test_are_refused(capsys, tmp_path):
    _refused(capsys, ["rig", "funnel", "--count", "300", "--results", str(tmp_path)],
             "'--count' option is for graincal rig drop")
    _refused(capsys, ["rig", "drop", "--mass", "0.5", "--results", str(tmp_path)],
             "'--mass' option is for graincal rig funnel")


def test_calibrate_draws_must_be_enough(capsys, tmp_path):
    _refused(capsys, ["calibrate", "--draws", "0", "--results", str(tmp_path)],
             "'--draws' option", ">= 10", "Got 0 instead")


def test_identify_rig_draws_must_be_enough(capsys, tmp_path):
    _refused(capsys, ["identify-rig", "--simulate", "--draws", "1", "--results",
                      str(tmp_path)], "'--draws' option of graincal identify-rig", ">= 2")


# ------------------------------------------------------------------ --set


def test_static_friction_below_dynamic_is_refused(capsys, tmp_path):
    _refused(capsys, ["rig", "funnel", "--set", "ppd=0.4", "--results", str(tmp_path)],
             "static friction pps = 0.31 (the setup's fixed value)",
             "dynamic friction ppd = 0.4 (--set)")


def test_static_friction_set_below_dynamic_on_the_wall_is_refused(capsys, tmp_path):
    _refused(capsys, ["rig", "drop", "--set", "static_friction_pw=0.2", "pbd=0.3",
                      "--results", str(tmp_path)], "particle-wall static friction pbs = 0.2",
             "pbd = 0.3")


@pytest.mark.parametrize("item, expected", [
    ("CB", "takes NAME=VALUE pairs"),
    ("CB=high", "takes NAME=VALUE pairs"),
    ("youngs_modulus=1e7", "must name contact parameters"),
    ("CB=1.5", "must be in [0.001, 1]"),
    ("ppd=-0.1", "must be a finite number >= 0"),
])
def test_bad_set_values_are_refused(capsys, tmp_path, item, expected):
    _refused(capsys, ["rig", "drop", "--set", item, "--results", str(tmp_path)],
             "'--set'", expected)


def test_set_takes_the_papers_symbols():
    point = preflight.contact_point(["CB=0.73", "ppd=0.25", "static_friction_pw=0.4"])
    assert point == {"restitution_pw": 0.73, "dynamic_friction_pp": 0.25,
                     "static_friction_pw": 0.4}


def test_published_refuses_a_results_file_before_its_statistics(capsys, tmp_path, monkeypatch):
    import graincal.published

    def computed(**kw):
        raise AssertionError("the statistics ran before the results folder was checked")

    monkeypatch.setattr(graincal.published, "calibrate_published", computed)
    afile = tmp_path / "afile"
    afile.write_text("")
    _refused(capsys, ["published", "--results", str(afile)],
             "'--results' option must name a folder", "which is a file")
