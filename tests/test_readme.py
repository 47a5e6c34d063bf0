"""The README's Quick start is what CI runs: exactly two commands."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).parents[1]


def _commands():
    spec = importlib.util.spec_from_file_location("readme_commands", ROOT / ".ci" / "readme_commands.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.quick_start_commands((ROOT / "README.md").read_text(encoding="utf-8"))


def test_quick_start_has_two_commands():
    cmds = _commands()
    assert len(cmds) == 2
    assert "graincal calibrate" in cmds[0] and "pip install" in cmds[0]
    assert '".[test,lammps]"' in cmds[1] and "pytest" in cmds[1]


def test_ci_runs_the_readme_commands():
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "readme_commands.py README.md" in ci


def _python_block_after(heading: str) -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text[text.index(heading):]
    start = section.index("```python\n") + len("```python\n")
    return section[start:section.index("```", start)]


def test_readme_dem_example_pours_spheres_into_the_box():
    """The README's first DEM run: every particle the inlet feeds (0.1 kg/s for 0.2 s of
    0.35 g spheres: 57) lands in the box, and by t = 0.6 s less than 1% of the potential
    energy they released (a fall of about 0.1 m) is left as kinetic energy."""
    import numpy as np

    env: dict = {}
    exec(_python_block_after("### DEM runs"), env)
    run = env["run"]
    mass = 1306 * 4 / 3 * np.pi * 0.004**3
    assert run.attrs["inserted"] == round(0.1 * 0.2 / mass)
    x = run.position[-1].values
    assert np.all(np.isfinite(x))
    assert np.all(np.abs(x[:, :2]) <= 0.05 - 0.004 * 0.99)
    assert np.all(x[:, 2] >= 0.004 * 0.99)
    released = run.attrs["inserted"] * mass * 9.81 * (0.1 - 0.004)
    assert float(run.kinetic_energy[-1]) < 0.01 * released


def test_readme_kernel_example_drops_polyhedra_into_the_box():
    """The README's kernel run: a section-method kernel is a convex polyhedron of the scan's
    size, and the kernels the inlet feeds (0.02 kg/s for 0.05 s of 0.38 g kernels: 3) end
    inside the box, on or above its floor, with no deep contact."""
    import numpy as np

    env: dict = {}
    exec(_python_block_after("### Kernel shapes"), env)
    kernel, drop = env["kernel"], env["drop"]
    assert np.all(np.abs(np.sort(kernel.extents) / [4.42e-3, 8.52e-3, 12.56e-3] - 1) < 0.05)
    assert drop.attrs["inserted"] == round(0.02 * 0.05 / (1306 * kernel.volume))
    x = drop.position[-1].values
    assert np.all(np.abs(x[:, :2]) < 0.03)
    assert np.all(x[:, 2] > 0.0015)  # the centroid of a lying kernel: above half its thickness
    assert drop.attrs["deep_pair_contact_steps"] == 0 and drop.attrs["deep_wall_contact_steps"] == 0


def test_readme_lammps_example_runs_clumps_in_lammps():
    """The README's LAMMPS run (where LAMMPS is installed): the polyhedral kernel becomes a
    12-sphere clump of the same mass, and the kernels the inlet feeds (0.02 kg/s for 0.1 s
    of 0.38 g kernels: 5) end in the box on 1 and on 2 ranks."""
    import numpy as np
    import pytest

    from dem.lammps import lammps_available

    if lammps_available() is not None:
        pytest.skip(lammps_available())
    env: dict = {}
    exec(_python_block_after("### The LAMMPS backend"), env)
    clump, kernel = env["clump"], env["kernel"]
    assert len(clump) == 12 and clump.mass(1306) == kernel.mass(1306)
    for run in (env["run"], env["run2"]):
        assert run.attrs["backend"] == "lammps" and run.attrs["clump_spheres"] == 12
        assert run.attrs["inserted"] == round(0.02 * 0.1 / kernel.mass(1306))
        x = run.position[-1].values
        assert np.all(np.isfinite(x)) and np.all(np.abs(x[:, :2]) < 0.05)
        assert np.all(x[:, 2] > 0) and np.all(x[:, 2] < 0.02)
    assert env["run2"].attrs["mpi_ranks"] == 2
    import dem

    assert "lammps_kept" in dem.available_backends()
