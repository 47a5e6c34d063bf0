"""dem.vtk.write_vtk: ParaView export of a DEM run, read back with meshio."""

import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import dem
from dem.vtk import write_vtk


@pytest.fixture(scope="module")
def run_ds():
    """Two glass spheres dropping onto a fixed steel floor, next to a baffle moving in +x."""
    steel = dem.Material("steel", 7800, 2e11, 0.3)
    glass = dem.Material("glass", 2500, 1e7, 0.25)
    floor = dem.plane_wall("floor", "steel", (0, 0, 0), (0, 0, 1), 0.1)
    baffle = dem.Wall("baffle", dem.plane_wall("b", "steel", (0.03, 0, 0.02), (-1, 0, 0),
                                               0.04).mesh, "steel",
                      motion=dem.Translation((0.5, 0, 0), start=0.01))
    scene = dem.Scene(
        materials=[steel, glass],
        interactions=[dem.Interaction("glass", "glass", 0.5, 0.5, 0.4),
                      dem.Interaction("glass", "steel", 0.5, 0.3, 0.3)],
        particles=[dem.Particles(dem.Sphere(0.004, "glass"), [[0, 0, 0.01], [0.0, 0.0, 0.02]])],
        walls=[floor, baffle], output=dem.Output(every=0.005))
    ds = dem.run(scene, dem.RunSpec(duration=0.03, threads=1))
    # make absences to filter: particle 1 gone in frame 2, nobody in frame 3
    ds = ds.copy(deep=True)
    ds["position"][2, 1, :] = np.nan
    ds["position"][3, :, :] = np.nan
    return ds


def _pvd(path):
    root = ET.parse(path).getroot()
    assert root.tag == "VTKFile" and root.get("type") == "Collection"
    return [(float(d.get("timestep")), int(d.get("part")), d.get("file"))
            for d in root.iter("DataSet")]


def _vertex_walls(ds):
    wall_of_vertex = np.full(ds.sizes["wall_vertex"], -1)
    wall_of_vertex[ds.wall_faces.values.reshape(-1)] = np.repeat(ds.wall_of_face.values, 3)
    return wall_of_vertex


def test_particles_round_trip(run_ds, tmp_path):
    pvd = write_vtk(run_ds, tmp_path / "out")
    assert pvd == tmp_path / "out" / "run.pvd" and pvd.is_file()
    entries = _pvd(pvd)
    particle_files = [f for _, part, f in entries if part == 0]
    assert len(particle_files) == run_ds.sizes["time"]
    for k, name in enumerate(particle_files):
        pos = run_ds.position.values[k]
        present = ~np.isnan(pos).any(axis=1)
        if not present.any():  # meshio cannot read an empty .vtu back; check the header
            piece = ET.parse(tmp_path / "out" / name).getroot().find(".//Piece")
            assert piece.get("NumberOfPoints") == "0"
            continue
        mesh = meshio.read(tmp_path / "out" / name)
        assert len(mesh.points) == present.sum()
        assert_allclose(mesh.points, pos[present], rtol=1e-12)
        assert_array_equal(mesh.point_data["id"], run_ds.particle.values[present])
        assert_allclose(mesh.point_data["radius"], run_ds.radius.values[present], rtol=1e-12)
        for var in ("velocity", "angular_velocity", "orientation"):
            assert_allclose(mesh.point_data[var], run_ds[var].values[k][present], rtol=1e-12)
        assert_array_equal(mesh.point_data["contact_count"],
                           run_ds.contact_count.values[k][present])
    assert_array_equal(meshio.read(tmp_path / "out" / particle_files[2]).point_data["id"], [0])


def test_walls_follow_displacement(run_ds, tmp_path):
    pvd = write_vtk(run_ds, tmp_path)
    wall_files = [f for _, part, f in _pvd(pvd) if part == 1]
    assert len(wall_files) == run_ds.sizes["time"]
    last = meshio.read(tmp_path / wall_files[-1])
    first = meshio.read(tmp_path / wall_files[0])
    v0 = run_ds.wall_vertices.values
    assert_allclose(first.points, v0, rtol=1e-12)
    assert_array_equal(last.cells_dict["triangle"], run_ds.wall_faces.values)
    assert_array_equal(last.cell_data["wall"][0], run_ds.wall_of_face.values)
    names = list(run_ds.wall.values)
    floor, baffle = names.index("floor"), names.index("baffle")
    disp = run_ds.wall_displacement.values[-1]
    assert disp[baffle, 0] > 0.009 and np.all(disp[floor] == 0)
    of_vertex = _vertex_walls(run_ds)
    assert_allclose(last.points[of_vertex == baffle], v0[of_vertex == baffle] + disp[baffle],
                    rtol=1e-12)
    assert_allclose(last.points[of_vertex == floor], v0[of_vertex == floor], rtol=1e-12)


def test_pvd_timesteps_and_every(run_ds, tmp_path):
    times = run_ds.time.values
    pvd = write_vtk(run_ds, tmp_path / "all", prefix="drop")
    assert pvd.name == "drop.pvd"
    entries = _pvd(pvd)
    for part in (0, 1):
        assert_allclose([t for t, p, _ in entries if p == part], times, rtol=1e-15)
    assert all((tmp_path / "all" / f).is_file() for _, _, f in entries)
    half = _pvd(write_vtk(run_ds, tmp_path / "half", every=2))
    for part, stem in ((0, "particles"), (1, "walls")):
        rows = [(t, f) for t, p, f in half if p == part]
        assert_allclose([t for t, _ in rows], times[::2], rtol=1e-15)
        assert [f for _, f in rows] == [f"{stem}_{k:04d}.vtu" for k in range(0, len(times), 2)]
    assert len(list((tmp_path / "half").glob("*.vtu"))) == 2 * len(times[::2])


def test_no_walls_no_wall_files(tmp_path):
    glass = dem.Material("glass", 2500, 1e7, 0.25)
    scene = dem.Scene(materials=[glass],
                      interactions=[dem.Interaction("glass", "glass", 0.5, 0.5, 0.4)],
                      particles=[dem.Particles(dem.Sphere(0.004, "glass"), [[0, 0, 0.01]])],
                      output=dem.Output(every=0.005, variables=("position",)))
    ds = dem.run(scene, dem.RunSpec(duration=0.01, threads=1))
    entries = _pvd(write_vtk(ds, tmp_path))
    assert {p for _, p, _ in entries} == {0} and len(entries) == ds.sizes["time"]
    assert not list(tmp_path.glob("walls_*"))
    mesh = meshio.read(tmp_path / entries[-1][2])
    assert set(mesh.point_data) == {"radius", "id"}
    assert_allclose(mesh.points, ds.position.values[-1], rtol=1e-12)


def test_errors(run_ds, tmp_path):
    with pytest.raises(ValueError, match=r"The 'every' parameter of write_vtk must be a "
                                         r"positive int\. Got 0 instead\."):
        write_vtk(run_ds, tmp_path, every=0)
    bad = run_ds.copy()
    bad.attrs = {**run_ds.attrs, "schema_version": "something/2"}
    with pytest.raises(ValueError, match="not a graincal DEM run"):
        write_vtk(bad, tmp_path)
    bare = run_ds.copy()
    bare.attrs = {}
    with pytest.raises(ValueError, match="not a graincal DEM run"):
        write_vtk(bare, tmp_path)
    with pytest.raises(ValueError, match="'run' parameter of write_vtk"):
        write_vtk({"position": 1}, tmp_path)
    for every in (-1, 1.5, True):
        with pytest.raises(ValueError, match="'every' parameter of write_vtk"):
            write_vtk(run_ds, tmp_path, every=every)
    for prefix in ("", "sub/run"):
        with pytest.raises(ValueError, match="'prefix' parameter of write_vtk"):
            write_vtk(run_ds, tmp_path, prefix=prefix)
    with pytest.raises(ValueError, match="'position'"):
        write_vtk(run_ds.drop_vars("position"), tmp_path)
    assert not list(tmp_path.iterdir())


def test_polyhedral_particles_are_written_as_their_hulls(tmp_path):
    """A run with two cubes writes each present cube's 12 triangles, placed where the run
    put the particle: the written vertices equal the template's world vertices."""
    import meshio
    from numpy.testing import assert_allclose

    pts = np.array([[x, y, z] for x in (-4e-3, 4e-3) for y in (-4e-3, 4e-3)
                    for z in (-4e-3, 4e-3)])
    cube = dem.Polyhedron(pts, "grain")
    s = dem.Scene(materials=[dem.Material("grain", 1200.0, 1e7), dem.Material("st", 7800, 1e9)],
                  interactions=[dem.Interaction("grain", "grain", 0.5, 0.5, 0.5),
                                dem.Interaction("grain", "st", 0.5, 0.5, 0.5)],
                  particles=[dem.Particles(cube, [[0, 0, 0.01], [0.02, 0, 0.006]],
                                           angular_velocities=[[3.0, 1.0, 0], [0, 0, 2.0]])],
                  walls=[dem.plane_wall("floor", "st", (0, 0, 0), (0, 0, 1), 0.1)],
                  output=dem.Output(every=0.01))
    run = dem.run(s, dem.RunSpec(duration=0.05, threads=1))
    pvd = dem.write_vtk(run, tmp_path)
    assert 'part="2" file="shapes_0005.vtu"' in pvd.read_text()
    mesh = meshio.read(tmp_path / "shapes_0005.vtu")
    assert mesh.cells_dict["triangle"].shape == (24, 3)
    placed = np.vstack([cube.world_vertices(run.position[5, p].values,
                                            run.orientation[5, p].values) for p in range(2)])
    assert_allclose(mesh.points, placed, atol=1e-12)
    assert sorted(set(mesh.cell_data["id"][0])) == [0, 1]
