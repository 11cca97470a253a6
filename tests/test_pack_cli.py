"""python -m packbed.pack: one packing to HDF5 + XDMF, refusing to overwrite."""

import subprocess
import sys
import xml.etree.ElementTree as ET

import h5py
import numpy as np
import pytest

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
    from packbed import campaign
    from packbed.config import expand_cases, load_config

    config = tmp_path / "c.yaml"
    config.write_text("replicas: 3\nadhesion: {hamaker: {hamaker_constant: 1.0e-19, "
                      "separation: 4.0e-10, density: 2500, length_scale: 0.01}}\n"
                      "box: {height: [0.8, 1.0]}\n")
    out = tmp_path / "bed.h5"
    assert main(["--config", str(config), "--case", "1", "--replica", "2", "--quiet",
                 "-o", str(out)]) == 0
    cfg = load_config(config)
    packing, _, _ = campaign.build_and_analyse(cfg, expand_cases(cfg)[1], 2)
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


def test_pack_refuses_renamed_options_and_mixed_variants(tmp_path, capsys):
    out = str(tmp_path / "x.h5")
    assert main(["--radius", "0.05", "-o", out]) == 2
    assert "--radius is now --radii" in capsys.readouterr().err
    assert main(["--box", "1", "1", "0.5", "-o", out]) == 2
    assert "--box is now --lx, --ly and --height" in capsys.readouterr().err
    assert main(["--lognormal", "0.02", "0.3", "0.01", "0.05", "--fractions", "1", "-o", out]) == 2
    assert "--lognormal replaces --fractions" in capsys.readouterr().err
    assert not (tmp_path / "x.h5").exists()


def test_pack_variant_options_build_that_model(tmp_path):
    out = tmp_path / "h.h5"
    assert main(["--hamaker", "1e-19", "4e-10", "2650", "2e-5", "--radii", "0.05", "0.025",
                 "--max-spheres", "30", "--height", "0.5", "-o", str(out), "--quiet"]) == 0
    with h5py.File(out) as f:
        params = f["parameters"]
        assert params["adhesion/hamaker/length_scale"][()] == 2e-5
        assert params["adhesion/hamaker/gravity"][()] == 9.81  # its default, from the tree
        np.testing.assert_array_equal(params["sizes/fractions"][()], [0.5, 0.5])  # equal
        assert params["box/height"][()] == 0.5
        assert params["stopping/max_spheres"][()] == 30


def test_a_variant_option_names_its_values_with_units_and_the_defaults_it_keeps(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert ("HAMAKER_CONSTANT: Hamaker constant A [J]; SEPARATION: intermolecular distance H0 [m]"
            in text)
    assert "the other keys at their defaults: gravity = 9.81 [m/s2], wall = false" in text
    assert "MEDIAN_RADIUS: volume-weighted median radius [L]; SIGMA: standard deviation" in text
