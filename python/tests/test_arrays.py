"""Arrays are read in place where they can be; bad input raises volslice's errors and the
interpreter goes on."""

import numpy as np
import pytest

import volslice
from conftest import ball_and_noise


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.int16, np.float32])
def test_c_contiguous_arrays_of_the_four_types_are_read_in_place(dtype):
    array = ball_and_noise(dtype=dtype)
    volume = volslice.Volume(array)
    assert volume._inner.shares_array
    assert volume._inner.data_address == array.ctypes.data
    assert volume.data is array


def test_other_dtypes_and_layouts_are_converted_once_with_a_warning():
    ball = ball_and_noise()
    with pytest.warns(UserWarning, match="float64 converted to float32"):
        widened = volslice.Volume(ball.astype(np.float64))
    assert widened.data.dtype == np.float32
    with pytest.warns(UserWarning, match="copied once"):
        strided = volslice.Volume(ball[:, ::2, :])
    assert strided.shape == (40, 18, 32)
    with pytest.warns(UserWarning, match="native byte order"):
        swapped = volslice.Volume(ball.astype(">f4"))
    with volslice.Renderer("64MiB") as r:
        assert np.array_equal(r.render(widened, size=(48, 40)), r.render(volslice.Volume(ball), size=(48, 40)))
        assert np.array_equal(r.render(swapped, size=(48, 40)), r.render(volslice.Volume(ball), size=(48, 40)))


def test_nan_is_set_to_the_minimum_in_a_copy_and_the_array_is_unchanged():
    ball = ball_and_noise()
    ball[3, 4, 5] = np.nan
    ball[6, 7, 8] = np.inf
    with pytest.warns(UserWarning, match="non-finite"):
        volume = volslice.Volume(ball)
    assert np.isnan(ball[3, 4, 5]) and np.isinf(ball[6, 7, 8]), "the caller's array was written"
    assert not volume._inner.shares_array
    assert np.isfinite(volume.range).all()
    with volslice.Renderer("64MiB") as r:
        assert np.isfinite(r.render(volume, size=(48, 40)).astype(float)).all()


BAD_ARRAYS = [
    (np.float32(3.0), "0 dimensions"),
    (np.zeros((4, 4), np.uint8), "2 dimensions"),
    (np.zeros((2, 3, 4, 5, 6), np.uint8), "5 dimensions"),
    (np.zeros((0, 4, 4), np.uint8), "empty"),
    (np.full((4, 4, 4), np.nan, np.float32), "no finite voxel"),
    (np.zeros((4, 4, 4), np.complex64), "dtype complex64"),
    (np.array([[["a"]]]), "dtype <U1"),
    (np.zeros((4, 4, 4), object), "dtype object"),
]


@pytest.mark.parametrize("array,message", BAD_ARRAYS, ids=[m for _, m in BAD_ARRAYS])
def test_a_bad_array_raises_a_volslice_error(array, message):
    with pytest.raises(volslice.VolsliceError, match=message):
        volslice.Volume(array)


def test_bad_channels_spacing_and_render_arguments_raise_and_the_renderer_goes_on():
    with pytest.raises(volslice.VolsliceError, match="channel_axis"):
        volslice.Volume(np.zeros((4, 4, 4), np.uint8), channel_axis=0)
    with pytest.raises(volslice.VolsliceError, match="9 channels"):
        volslice.Volume(np.zeros((9, 4, 4, 4), np.uint8), channel_axis=0)
    with pytest.raises(volslice.VolsliceError, match="spacing"):
        volslice.Volume(np.zeros((4, 4, 4), np.uint8), spacing=(1, 0, 1))
    with pytest.raises(volslice.VolsliceError, match="spacing"):
        volslice.Volume(np.zeros((4, 4, 4), np.uint8), spacing=(1, 2))
    volume = volslice.Volume(ball_and_noise())
    with volslice.Renderer("64MiB") as r:
        bad = [
            dict(tf="no-such-tf"), dict(mode="sideways"), dict(blend="average"),
            dict(size=(0, 10)), dict(size=(10,)), dict(step=-1.0), dict(range=(5.0, 5.0)),
            dict(camera={"target": (0, 0, 0)}), dict(camera={"eye": (1, 2)}),
            dict(clip_box=(1, 2, 3)), dict(azimuth=float("nan")), dict(drawing="painted"),
        ]
        for kwargs in bad:
            with pytest.raises(volslice.VolsliceError):
                r.render(volume, **kwargs)
        with pytest.raises(volslice.VolsliceError):
            r.render(np.zeros((4, 4, 4)))
        with pytest.raises(volslice.BudgetError):
            r.render(volume, size=(8192, 8192))
        # The renderer survived all of it.
        assert r.render(volume, size=(48, 40)).shape == (40, 48, 3)


def test_a_bad_file_is_a_format_error_naming_the_file_and_the_field(tmp_path):
    bad = tmp_path / "bad.nrrd"
    bad.write_bytes(b"NRRD0004\ntype: uint8\ndimension: 3\nsizes: 4 4\nencoding: raw\n\n" + bytes(64))
    with pytest.raises(volslice.FormatError) as e:
        volslice.load(bad)
    assert e.value.path == str(bad) and e.value.field == "sizes", (e.value.path, e.value.field, e.value)
    with pytest.raises(volslice.FormatError) as e:
        volslice.load(tmp_path / "missing.nii")
    assert "missing.nii" in str(e.value) and e.value.field is None
    with pytest.raises(volslice.VolsliceError, match="orientation"):
        volslice.load(bad, orientation="lps")


def test_a_loaded_volume_shows_its_voxels_read_only_without_a_copy():
    volume = volslice.load("synthetic:sphere:24")
    data = volume.data
    assert data.shape == volume.shape == (24, 24, 24)
    assert not data.flags.writeable
    assert data.ctypes.data == volume._inner.data_address
    with pytest.raises(ValueError):
        data[0, 0, 0] = 1
    assert (data.min(), data.max()) == volume.range
