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
            "--radii",
            "0.05",
            "0.025",
            "--fractions",
            "0.5",
            "0.5",
            "--K",
            "0.2",
            "--seed",
            "3",
            "--lx",
            "0.5",
            "--ly",
            "0.5",
            "--height",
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
            "--radii",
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
    assert "adhesion.K: 1.5 is not allowed: a number in [0, 1]" in done.stderr
    assert "Traceback" not in done.stderr


def test_pack_from_a_config_writes_exactly_the_sweeps_packing(tmp_path, capsys):
    from packbed import sweep
    from packbed.config import expand_cases, load_config

    config = tmp_path / "c.yaml"
    config.write_text("replicas: 3\nadhesion: {hamaker: {hamaker_constant: 1.0e-19, "
                      "separation: 4.0e-10, density: 2500, length_scale: 0.01}}\n"
                      "box: {height: [0.8, 1.0]}\n")
    out = tmp_path / "bed.h5"
    assert main(["--config", str(config), "--case", "1", "--replica", "2", "--quiet",
                 "-o", str(out)]) == 0
    cfg = load_config(config)
    packing, _, _ = sweep.build_and_analyse(cfg, expand_cases(cfg)[1], 2)
    with h5py.File(out, "r") as f:
        np.testing.assert_array_equal(f["centers"][()], packing.centers)
        assert f.attrs["seed_entropy"].tolist() == [2016, 1, 2]
        assert f["parameters/adhesion/hamaker/density"][()] == 2500.0
        assert f["parameters/box/height"][()] == 1.0
    for argv, message in ((["--case", "2"], "cases 0..1"), (["--replica", "3"], "replicas 0..2"),
                          (["--K", "0.3"], "--config replaces --K")):
        assert main(["--config", str(config), *argv, "-o", str(tmp_path / "x.h5")]) == 2
        assert message in capsys.readouterr().err
    assert main(["--case", "1", "-o", str(tmp_path / "x.h5")]) == 2
    assert "go with --config" in capsys.readouterr().err


def test_pack_refuses_an_output_in_a_missing_directory_before_building(tmp_path, capsys):
    assert main(["--max-spheres", "10", "-o", str(tmp_path / "nodir" / "x.h5")]) == 2
    assert "is not a directory: create it first" in capsys.readouterr().err


def test_pack_from_a_config_keeps_its_length_unit(tmp_path):
    config = tmp_path / "mm.yaml"
    config.write_text("length_unit: mm\nbox: {lx: 2, ly: 2, height: 2}\n"
                      "sizes: {radii: [0.1]}\nreplicas: 2\nstopping: {max_spheres: 50}\n")
    out = tmp_path / "bed.h5"
    assert main(["--config", str(config), "-o", str(out), "--quiet"]) == 0
    with h5py.File(out) as f:
        assert f.attrs["length_unit"] == "mm"
        assert f["centers"].attrs["units"] == "mm"
        assert f["radii"].attrs["units"] == "mm"
