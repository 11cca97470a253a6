"""python -m packbed.pack: one packing to HDF5 + XDMF, refusing to overwrite."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np

from packbed.pack import main


def test_pack_writes_hdf5_and_xdmf(tmp_path, capsys):
    out = tmp_path / "bed.h5"
    code = main(
        [
            "--radius",
            "0.05",
            "0.025",
            "--fraction",
            "0.5",
            "0.5",
            "--K",
            "0.2",
            "--seed",
            "3",
            "--box",
            "0.5",
            "0.5",
            "0.4",
            "-o",
            str(out),
            "--quiet",
        ]
    )
    assert code == 0
    assert "spheres" in capsys.readouterr().out
    with h5py.File(out, "r") as f:
        centers = f["centers"][()]
        radii = f["radii"][()]
        assert centers.shape == (radii.size, 3)
        assert set(np.unique(radii)) == {0.05, 0.025}
        assert f.attrs["n_spheres"] == radii.size
        assert f.attrs["seed"] == 3
        assert "packbed.pack" in f.attrs["command"]
        assert np.all(centers[:, 2] + radii <= 0.4)
    xdmf = ET.parse(out.with_suffix(".xdmf")).getroot()
    items = [item.text.strip() for item in xdmf.iter("DataItem")]
    assert "bed.h5:/centers" in items
    assert "bed.h5:/radii" in items
    # Never overwrite silently.
    assert main(["-o", str(out), "--quiet"]) == 2
    assert "exists" in capsys.readouterr().err
    assert main(["-o", str(out), "--quiet", "--overwrite", "--max-spheres", "10"]) == 0
    with h5py.File(out, "r") as f:
        assert f["radii"].shape == (10,)


def test_pack_rejects_bad_input_with_a_clear_message(tmp_path):
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "packbed.pack",
            "--radius",
            "0.05",
            "--K",
            "1.5",
            "-o",
            str(tmp_path / "x.h5"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2
    assert "adhesion.K = 1.5" in done.stderr
    assert "Traceback" not in done.stderr
