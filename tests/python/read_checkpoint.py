"""Opens a checkpoint group written by the Rust test `zarr_python_reads_a_checkpoint`
(tests/store.rs) with zarr-python 3 and checks its values and attributes.

Usage: python3 tests/python/read_checkpoint.py <checkpoint folder>
Needs: zarr >= 3, numpy; blake3 (optional) to recheck the digests too.
"""
import math
import sys

import numpy as np
import zarr


def main(path):
    g = zarr.open_group(path, mode="r")
    attrs = dict(g.attrs)
    assert attrs["whirl"]["format"] == 2 and attrs["whirl"]["kind"] == "checkpoint", attrs["whirl"]
    assert attrs["step"] == 1000
    assert attrs["time_s"] == 0.005000000000000001
    assert attrs["key"]["motor_force_dyne"] == 2.2e-12

    pos = g["positions"][...]
    assert pos.shape == (7, 3) and pos.dtype == np.float64, (pos.shape, pos.dtype)
    for i in range(7):
        want = [math.sin(i), math.cos(i) * 1e-7, 0.1 * i - 3.0]
        assert np.allclose(pos[i], want, rtol=1e-15, atol=0), (i, pos[i], want)
        assert pos[i, 2] == want[2]

    assert list(g["anchors"][...]) == [0, 5, 6, 2**32 - 1]
    assert g["anchors"].dtype == np.uint32
    assert list(g["rng"][...]) == [2**64 - 1, 0, 0x0123456789ABCDEF]
    assert list(g["offsets"][...]) == [-(2**63), -1, 0, 2**63 - 1]
    assert bytes(g["blob"][...]) == b"opaque state"
    assert g["empty"].shape == (0, 3)
    assert g["scalar"].shape == () and g["scalar"][...] == 42.5
    sp = g["specials"][...]
    assert math.isnan(sp[0]) and sp[1] == 0.0 and math.copysign(1, sp[1]) == -1
    assert sp[2] == math.inf
    assert sp[4:5].view(np.uint64)[0] == 0x7FF8DEADBEEF0001

    # The digests are blake3 of the little-endian C-order bytes.
    try:
        import blake3
    except ImportError:
        print("blake3 not installed: digests not rechecked")
        blake3 = None
    for name, d in attrs["digests"].items():
        a = g[name][...]
        assert list(a.shape) == d["shape"], (name, a.shape, d["shape"])
        assert str(a.dtype) == d["dtype"], (name, a.dtype, d["dtype"])
        if blake3 is not None:
            le = np.ascontiguousarray(a).astype(a.dtype.newbyteorder("<")).tobytes()
            assert blake3.blake3(le).hexdigest() == d["blake3"], name
    print("ok:", path)


if __name__ == "__main__":
    main(sys.argv[1])
