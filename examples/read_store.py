"""Reads a whirl store with zarr-python 3 and numpy, without whirl.

    python3 examples/read_store.py [STORE] [--key KEY] [--json]

STORE defaults to ./whirl-store. Lists every entry (its key, its kind, and for a run trajectory
the study node that wrote it, its checkpoint steps and its time-series length); then, for each
trajectory (or only the one whose key starts with KEY), loads the last checkpoint and the whole
time series as numpy arrays and prints them with their units, and who wrote each (the
provenance: whirl's version and source commit, host, threads, command line, date). With --json,
prints one JSON object instead (what tests/export.rs compares with `whirl show --json`).

The layout (docs/studies.md):
  STORE/store.json                             {"whirl_store_format": 2}
  STORE/entries/<key>/                         a Zarr v3 group; attrs["whirl"]["kind"] is
                                               "result" or "trajectory"
  STORE/entries/<key>/checkpoints/<step:012>/  a checkpoint: positions [points, 3], scalars
                                               [time, motor angle, tip azimuth], step, and
                                               markers / velocity when the scene has them;
                                               attrs["units"] gives each array's unit
  STORE/entries/<key>/series/<end:012>/        time-series segments: step, time (s) and one
                                               array per column; a column's unit is the suffix
                                               of its name (tip_height_nm: nm, ...)
Units: whirl stores CGS (cm, s, dyne, erg); names ending in _nm are nanometres.
"""
import argparse
import json
import os
import sys

import numpy as np
import zarr

# Column-name suffixes and their units (the store's convention: a name carries its unit).
SUFFIX_UNITS = [
    ("_cm_per_s", "cm/s"),
    ("_dyne_cm", "dyne cm"),
    ("_rad", "rad"),
    ("_nm", "nm"),
    ("_deg", "deg"),
    ("_erg", "erg"),
    ("_s", "s"),
]


def unit_of(name):
    """The unit of a time-series column, from its name."""
    for suffix, unit in SUFFIX_UNITS:
        if name.endswith(suffix):
            return unit
    return "-"


def entries(store):
    """(key, group) of every entry."""
    root = os.path.join(store, "entries")
    for key in sorted(os.listdir(root)):
        if os.path.isfile(os.path.join(root, key, "zarr.json")):
            yield key, zarr.open_group(os.path.join(root, key), mode="r")


def checkpoint_steps(run):
    """The saved steps of a trajectory, ascending."""
    if "checkpoints" not in run:
        return []
    return sorted(int(s) for s in run["checkpoints"].group_keys())


def load_checkpoint(run, step):
    """A checkpoint's arrays as numpy, its attributes, and the units of its arrays."""
    cp = run["checkpoints"][f"{step:012d}"]
    attrs = dict(cp.attrs)
    arrays = {name: a[...] for name, a in cp.arrays()}
    return arrays, attrs, attrs["units"]


def load_series(run):
    """The whole time series: {"step": uint64, "time": float64 (s), column: float64}.

    Segments are chained as whirl reads them: in order of their end step, a segment whose
    `after` is the end so far is appended, one whose `after` is earlier is the leftover of an
    interrupted cut-back and is skipped, and one whose `after` is later means a gap (an error).
    """
    if "series" not in run:
        return {}
    names = sorted(run["series"].group_keys(), key=int)
    end, parts = None, []
    for name in names:
        seg = run["series"][name]
        after = seg.attrs["after"]
        if after != end:
            if end is not None and (after is None or after < end):
                continue
            raise ValueError(f"series segment {name} starts after {after}, not after {end}: a gap")
        parts.append(seg)
        end = seg.attrs["end"]
    if not parts:
        return {}
    columns = ["step", "time"] + list(parts[0].attrs["columns"])
    return {c: np.concatenate([p[c][...] for p in parts]) for c in columns}


def provenance(group):
    """Who wrote a group (attrs["whirl"]["provenance"]): whirl's version, its source commit and
    whether the tree was modified ("clean", "modified", "unknown"), the host, the solver threads,
    the command line and the date (UTC); None for a group of a whirl before it recorded this."""
    return group.attrs.get("whirl", {}).get("provenance")


def builds(run):
    """The whirl builds (version, commit, tree) that wrote a trajectory's checkpoints, sorted:
    more than one when the run was resumed by another build."""
    if "checkpoints" not in run:
        return []
    found = set()
    for name in run["checkpoints"].group_keys():
        p = provenance(run["checkpoints"][name])
        found.add(None if p is None else (p["version"], p["commit"], p["tree"]))
    return sorted(found, key=lambda b: ("",) if b is None else b)


def written_by(p):
    """One line of a provenance record."""
    if p is None:
        return "not recorded (a whirl before provenance)"
    return (
        f"whirl {p['version']}, commit {p['commit'][:12]} ({p['tree']}), on {p['host']} at "
        f"{p['date']}, {p['threads']} threads: {' '.join(p['command'])}"
    )


def describe(store, only=None):
    """Everything this script reads, as plain Python values."""
    out = {"store": store, "entries": []}
    for key, g in entries(store):
        kind = g.attrs.get("whirl", {}).get("kind")
        e = {"key": key, "kind": kind}
        if kind == "trajectory":
            steps = checkpoint_steps(g)
            e["checkpoints"] = steps
            if steps and (only is None or key.startswith(only)):
                arrays, attrs, units = load_checkpoint(g, steps[-1])
                x = arrays["positions"]
                e["node"] = attrs["node"]
                e["last_checkpoint"] = {
                    "step": int(arrays["step"][0]),
                    "time_s": float(arrays["scalars"][0]),
                    "positions_shape": list(x.shape),
                    "positions_unit": units["positions"],
                    "first_point_nm": (x[0] / 1e-7).tolist(),
                    "last_point_nm": (x[-1] / 1e-7).tolist(),
                    "markers": int(arrays["markers"].shape[0]) if "markers" in arrays else 0,
                    "provenance": attrs["whirl"].get("provenance"),
                }
                e["builds"] = [None if b is None else list(b) for b in builds(g)]
                series = load_series(g)
                e["series"] = {
                    "rows": int(len(series.get("step", []))),
                    "columns": {
                        c: {"unit": "s" if c == "time" else unit_of(c), "last": float(v[-1])}
                        for c, v in series.items()
                        if c != "step" and len(v)
                    },
                    "last_step": int(series["step"][-1]) if len(series.get("step", [])) else None,
                }
                if len(series.get("time", [])) >= 2:
                    t, angle = series["time"], series["motor_angle_rad"]
                    e["series"]["motor_frequency_hz"] = float(
                        np.polyfit(t, angle, 1)[0] / (2 * np.pi)
                    )
        elif kind == "result":
            e["attributes"] = sorted(k for k in g.attrs.keys() if k not in ("whirl", "digests"))
            e["arrays"] = {name: list(a.shape) for name, a in g.arrays()}
            e["provenance"] = provenance(g)
        out["entries"].append(e)
    return out


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("store", nargs="?", default="whirl-store")
    p.add_argument("--key", help="only this trajectory (a key prefix)")
    p.add_argument("--json", action="store_true", help="one JSON object instead of text")
    args = p.parse_args()
    if not os.path.isfile(os.path.join(args.store, "store.json")):
        sys.exit(f"{args.store}: not a whirl store (no store.json); pass the store folder")
    d = describe(args.store, args.key)
    if args.json:
        print(json.dumps(d))
        return
    print(f"store {args.store}: {len(d['entries'])} entries")
    for e in d["entries"]:
        line = f"  {e['key'][:16]}  {e['kind']}"
        if e["kind"] == "trajectory":
            line += f"  {e.get('node', '')}  checkpoints at steps {e['checkpoints']}"
        else:
            line += f"  attributes {', '.join(e.get('attributes', []))}"
        print(line)
        if "provenance" in e:
            print(f"    written by {written_by(e['provenance'])}")
    for e in d["entries"]:
        if "last_checkpoint" not in e:
            continue
        c, s = e["last_checkpoint"], e["series"]
        print(f"\n{e['node']} ({e['key'][:16]}):")
        print(
            f"  checkpoint at step {c['step']}, t = {c['time_s']:.6g} s: positions "
            f"{tuple(c['positions_shape'])} in {c['positions_unit']}; first point "
            f"{np.round(c['first_point_nm'], 3).tolist()} nm; {c['markers']} markers"
        )
        print(f"  written by {written_by(c['provenance'])}")
        if len(e["builds"]) > 1:
            print(f"  WARNING: its checkpoints come from {len(e['builds'])} builds: {e['builds']}")
        print(f"  time series: {s['rows']} samples up to step {s['last_step']}; last sample:")
        for name, col in s["columns"].items():
            print(f"    {name:<28} {col['last']:.6g} {col['unit']}")
        if "motor_frequency_hz" in s:
            print(f"  motor frequency (slope of the motor angle): {s['motor_frequency_hz']:.4g} Hz")


if __name__ == "__main__":
    main()
