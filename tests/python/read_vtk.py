"""Reads what `whirl export --vtk` wrote with VTK's own XML reader (the one ParaView uses) and
checks it against the store, read independently with zarr-python 3. Run by tests/export.rs.

Usage: python3 tests/python/read_vtk.py MANIFEST.json
  MANIFEST: {"lattice": <lattice entry folder>,
             "branches": [{"node", "dir", "trajectory", "checkpoints": [steps]}]}
Needs: vtk (pip package), zarr >= 3, numpy. Prints one JSON object with what it read.

Checked for every branch and checkpoint:
- filament.pvd / markers.pvd list exactly the checkpoints, in order, with their time_s;
- every .vtp reads without a VTK error or warning;
- points = the checkpoint's positions in nm (bit for bit: cm / 1e-7), markers likewise;
- lines = the lattice entry's link table (link_k1, link_k2), in order;
- layer, subunit and motor flags follow the point numbering (outer 0..N, inner N..2N);
- elastic_force_dyne = the linear law's link forces plus the axis springs, recomputed here;
- force_dyne - elastic_force_dyne = the motor force c T_mot on the outer motor points only;
- strain = |X_k1 - X_k2| / L0 - 1; field data TimeValue, step and units.
"""
import json
import sys
import xml.etree.ElementTree as ET

import numpy as np
import zarr

# Only the modules needed (no rendering, so no OpenGL or X libraries).
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkVersion
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

CM_PER_NM = 1e-7


def read_vtp(path):
    """The PolyData of `path`, failing on any VTK error or warning."""
    messages = []
    reader = vtkXMLPolyDataReader()
    for event in ("ErrorEvent", "WarningEvent"):
        reader.AddObserver(event, lambda obj, ev: messages.append(ev))
    reader.SetFileName(str(path))
    reader.Update()
    assert not messages, (path, messages)
    assert reader.GetErrorCode() == 0, (path, reader.GetErrorCode())
    data = reader.GetOutput()
    assert data.GetNumberOfPoints() > 0, path
    return data


def pvd(path):
    """(timestep, file) of a .pvd collection."""
    root = ET.parse(path).getroot()
    assert root.get("type") == "Collection", path
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def field(data, name):
    a = data.GetFieldData().GetAbstractArray(name)
    assert a is not None, name
    return a


def units(data):
    a = field(data, "units")
    return [a.GetValue(i) for i in range(a.GetNumberOfValues())]


def elastic_force(x, lat, scene, half, length):
    """The linear law's link forces and the axis springs (dyne), as model.rs defines them."""
    s0 = scene["lattice"]["stiffness_dyne_per_cm"]
    k1, k2 = lat["link_k1"][...].astype(np.int64), lat["link_k2"][...].astype(np.int64)
    rest = lat["rest_length"][...]
    f = np.zeros_like(x)
    d = x[k1] - x[k2]
    ln = np.linalg.norm(d, axis=1)
    fk1 = (-s0 * (ln - rest) / ln)[:, None] * d
    np.add.at(f, k1, fk1)
    np.add.at(f, k2, -fk1)
    off = np.array(scene["offset_nm"]) * CM_PER_NM
    shift = np.array([half + off[0], half + off[1], half - 0.5 * length + off[2]])
    pts = lat["axis_points"][...].astype(np.int64)
    anchor = lat["axis_anchor"][...] + shift
    r0 = lat["axis_rest_length"][...]
    sa = scene["lattice"]["axis_stiffness_per_s0"] * s0
    d = x[pts] - anchor
    ln = np.linalg.norm(d, axis=1)
    np.add.at(f, pts, (-sa * (ln - r0) / ln)[:, None] * d)
    return f, shift


def check_branch(b, lat, lat_attrs):
    run = zarr.open_group(b["trajectory"], mode="r")
    steps = b["checkpoints"]
    fil = pvd(f"{b['dir']}/filament.pvd")
    assert [f for _, f in fil] == [f"filament_{s:012d}.vtp" for s in steps], fil
    times = [t for t, _ in fil]
    assert times == sorted(times) and len(set(times)) == len(times), times
    k1, k2 = lat["link_k1"][...], lat["link_k2"][...]
    n_links = len(k1)
    forces = []
    markers_pvd = None
    for (t, file), step in zip(fil, steps):
        cp = run["checkpoints"][f"{step:012d}"]
        attrs = dict(cp.attrs)
        scene = attrs["scene"]
        assert scene["spring"] == {"law": "linear"}, scene["spring"]
        assert t == attrs["time_s"], (t, attrs["time_s"])
        x = cp["positions"][...]
        n = x.shape[0]
        data = read_vtp(f"{b['dir']}/{file}")
        assert data.GetNumberOfPoints() == n, (data.GetNumberOfPoints(), n)
        pts = vtk_to_numpy(data.GetPoints().GetData())
        assert pts.dtype == np.float64
        assert np.array_equal(pts, x / CM_PER_NM), (file, np.abs(pts - x / CM_PER_NM).max())
        # Links: two-point lines in the lattice entry's order.
        assert data.GetNumberOfLines() == n_links, (data.GetNumberOfLines(), n_links)
        assert data.GetNumberOfCells() == n_links
        conn = vtk_to_numpy(data.GetLines().GetConnectivityArray()).reshape(-1, 2)
        assert np.array_equal(conn[:, 0], k1) and np.array_equal(conn[:, 1], k2), file
        offsets = vtk_to_numpy(data.GetLines().GetOffsetsArray())
        assert np.array_equal(offsets, 2 * np.arange(n_links + 1)), offsets[:4]
        pd = data.GetPointData()
        half_n = n // 2
        m = scene["lattice"]["motor_subunits"]
        layer = vtk_to_numpy(pd.GetArray("layer"))
        assert np.array_equal(layer, np.repeat([0, 1], half_n)), layer
        subunit = vtk_to_numpy(pd.GetArray("subunit"))
        assert np.array_equal(subunit, np.tile(np.arange(half_n), 2))
        motor = vtk_to_numpy(pd.GetArray("motor"))
        assert np.array_equal(motor, (subunit < m).astype(np.uint8))
        # Forces, recomputed independently.
        fe = vtk_to_numpy(pd.GetArray("elastic_force_dyne"))
        ft = vtk_to_numpy(pd.GetArray("force_dyne"))
        assert fe.shape == (n, 3) and ft.shape == (n, 3)
        half = 0.5 * scene["box_nm"] * CM_PER_NM
        want, shift = elastic_force(x, lat, scene, half, lat_attrs["length_nm"] * CM_PER_NM)
        scale = np.abs(want).max()
        assert scale > 0
        assert np.abs(fe - want).max() <= 1e-9 * scale, (file, np.abs(fe - want).max(), scale)
        c = scene["motor_force_dyne"]
        r = x[:, :2] - shift[:2]
        rn = np.linalg.norm(r, axis=1)
        mot = np.zeros_like(x)
        outer_motor = np.arange(n) < m
        mot[outer_motor, 0] = -c * r[outer_motor, 1] / rn[outer_motor]
        mot[outer_motor, 1] = c * r[outer_motor, 0] / rn[outer_motor]
        # The motor is a couple: each point's c T less the mean of the motor forces.
        mot[outer_motor, :2] -= mot[outer_motor, :2].mean(axis=0)
        assert np.abs(mot.sum(axis=0)).max() <= 1e-12 * c * m
        assert np.abs((ft - fe) - mot).max() <= 1e-9 * c, (file, np.abs((ft - fe) - mot).max())
        strain = vtk_to_numpy(data.GetCellData().GetArray("strain"))
        ln = np.linalg.norm(x[k1] - x[k2], axis=1)
        assert np.allclose(strain, ln / lat["rest_length"][...] - 1, rtol=0, atol=1e-12)
        inter = vtk_to_numpy(data.GetCellData().GetArray("inter_layer"))
        assert np.array_equal(inter, ((k1 < half_n) & (k2 >= half_n)).astype(np.uint8))
        # Field data.
        assert field(data, "TimeValue").GetValue(0) == attrs["time_s"]
        assert field(data, "step").GetValue(0) == step
        assert "position_nm: nm" in units(data) and "force_dyne: dyne" in units(data)
        forces.append(float(np.abs(fe).max()))
        # Markers.
        if "markers" in cp:
            if markers_pvd is None:
                markers_pvd = pvd(f"{b['dir']}/markers.pvd")
                assert [f for _, f in markers_pvd] == [f"markers_{s:012d}.vtp" for s in steps]
                assert [t for t, _ in markers_pvd] == times
            mk = cp["markers"][...]
            md = read_vtp(f"{b['dir']}/markers_{step:012d}.vtp")
            assert md.GetNumberOfPoints() == len(mk)
            assert md.GetNumberOfVerts() == len(mk)
            mp = vtk_to_numpy(md.GetPoints().GetData())
            assert np.array_equal(mp, mk / CM_PER_NM), np.abs(mp - mk / CM_PER_NM).max()
            assert field(md, "TimeValue").GetValue(0) == attrs["time_s"]
    return {
        "node": b["node"],
        "points": int(n),
        "lines": int(n_links),
        "steps": steps,
        "times": times,
        "markers": 0 if markers_pvd is None else len(markers_pvd),
        "max_elastic_force_dyne": forces,
    }


def main(manifest):
    with open(manifest) as f:
        m = json.load(f)
    lat = zarr.open_group(m["lattice"], mode="r")
    lat_attrs = dict(lat.attrs)
    out = [check_branch(b, lat, lat_attrs) for b in m["branches"]]
    print(json.dumps({"vtk": vtkVersion.GetVTKVersion(), "branches": out}))


if __name__ == "__main__":
    main(sys.argv[1])
