"""volslice's readers against the test files of two peers, as a user with their own files
meets them (issue 39): pydicom's RT Doses (`rtdose.dcm`, native; `rtdose_rle.dcm`, RLE with
nearly every attribute stored as UN) must read as pydicom's arrays times DoseGridScaling, in
RAS; nibabel's ANALYZE 7.5 `analyze.hdr` as nibabel's array, in data order. Skipped, saying so,
where the peer or its file is missing."""

import os

import numpy as np
import pytest

import volslice


def pydicom_file(name):
    pydicom = pytest.importorskip("pydicom")
    from pydicom.data import get_testdata_file

    path = get_testdata_file(name)
    if path is None:
        pytest.skip(f"pydicom's test file {name} is not installed")
    return pydicom, path


@pytest.mark.parametrize("name", ["rtdose.dcm", "rtdose_rle.dcm"])
def test_pydicoms_rt_doses_read_as_pydicom_reads_them(name):
    pydicom, path = pydicom_file(name)
    ds = pydicom.dcmread(path)
    dose = ds.pixel_array.astype(np.float64) * float(ds.DoseGridScaling)
    # Frames placed by GridFrameOffsetVector, increasing here; rows along LPS +x and columns
    # along +y (ImageOrientationPatient 1 0 0 0 1 0), so in RAS x and y reverse.
    offsets = [float(o) for o in ds.GridFrameOffsetVector]
    assert offsets == sorted(offsets)
    expected = dose[:, ::-1, ::-1].astype(np.float32)
    volume = volslice.load(path)
    assert volume.shape == (15, 10, 10)
    assert volume.data.dtype == np.float32
    np.testing.assert_array_equal(volume.data, expected)
    assert volume.spacing == (5.0, 10.0, 10.0)
    assert "DoseGridScaling" in volume.provenance["details"]["dose"], volume.provenance
    assert volume.provenance["value_unit"] == "relative dose (DoseUnits RELATIVE)"


def test_nibabels_analyze_reads_as_nibabel_reads_it():
    nib = pytest.importorskip("nibabel")
    from nibabel.testing import data_path

    path = os.path.join(data_path, "analyze.hdr")
    if not os.path.exists(path.replace(".hdr", ".img")):
        # nibabel's wheels hold the header alone: volslice must say the data file is missing.
        with pytest.raises(volslice.VolsliceError, match=r"analyze\.img"):
            volslice.load(path)
        pytest.skip("nibabel's analyze.img is not installed (its wheels hold the .hdr alone)")
    expected = np.asarray(nib.load(path).dataobj)
    volume = volslice.load(path)
    # Data order: nibabel's (x, y, z) array is volslice's (z, y, x) transposed.
    np.testing.assert_array_equal(volume.data, np.transpose(expected, (2, 1, 0)))
