"""Renders from Python equal the command line's, to the bit; the ledger, the budget and
threads behave as documented."""

import json
import threading

import numpy as np
import pytest

import volslice
from conftest import SHARED_DATA, assert_not_blank, ball_and_noise, read_png, write_nrrd

SIZE = (96, 80)


@pytest.mark.parametrize("dtype", [np.uint8, np.uint16, np.int16, np.float32])
def test_an_array_renders_as_the_cli_renders_the_same_voxels_written_as_nrrd(tmp_path, cli, dtype):
    array = ball_and_noise(dtype=dtype)
    spacing = (1.5, 1.0, 0.75)
    nrrd = tmp_path / "ball.nrrd"
    write_nrrd(nrrd, array, spacing)
    cli("render", nrrd, "--tf", "ramp", "--size", "96x80", "--budget", "64MiB", "--shading",
        "--eye", "90,-120,60", "-o", tmp_path / "cli.png")
    expected = read_png(tmp_path / "cli.png")
    with volslice.Renderer("64MiB") as r:
        volume = volslice.Volume(array, spacing=spacing)
        assert volume.shape == array.shape and volume.spacing == spacing
        image = r.render(volume, tf="ramp", size=SIZE, shading=True,
                         camera={"eye": (90, -120, 60)})
    assert image.shape == (80, 96, 3) and image.dtype == np.uint8
    assert_not_blank(image)
    assert np.array_equal(image, expected), f"{np.count_nonzero(image != expected)} bytes differ"


def test_a_loaded_file_renders_as_the_cli_renders_it(tmp_path, cli):
    nrrd = tmp_path / "ball.nrrd"
    write_nrrd(nrrd, ball_and_noise(dtype=np.uint16), (1.0, 2.0, 1.0))
    cli("render", nrrd, "--tf", "mri", "--size", "96x80", "--budget", "64MiB", "--mode",
        "object", "-o", tmp_path / "cli.png")
    volume = volslice.load(nrrd)
    assert volume.path == str(nrrd) and volume.provenance["format"].lower().startswith("nrrd")
    assert volume.shape == (40, 36, 32) and volume.spacing == (1.0, 2.0, 1.0)
    with volslice.Renderer("64MiB") as r:
        image = r.render(volume, tf="mri", size=SIZE, mode="object")
    assert_not_blank(image)
    assert np.array_equal(image, read_png(tmp_path / "cli.png"))


def test_the_shared_ct_head_loads_with_its_voxels_and_renders_as_the_cli_renders_it(tmp_path, cli):
    ct = SHARED_DATA / "ct_head_invesalius.nrrd"
    if not ct.exists():
        pytest.skip(f"skipped: {ct} is absent (the shared scans are not here)")
    import hashlib
    manifest = json.loads((SHARED_DATA / "manifest.json").read_text())
    entry = next(e for e in (manifest if isinstance(manifest, list) else manifest.get("files", manifest.values()))
                 if "ct_head" in json.dumps(e))
    volume = volslice.load(ct, orientation="data")
    digest = hashlib.sha256(np.ascontiguousarray(volume.data).astype(volume.data.dtype.newbyteorder("<")).tobytes()).hexdigest()
    assert digest in json.dumps(entry), "the voxels read are not the manifest's"
    cli("render", ct, "--orientation", "data", "--tf", "ct-bone", "--size", "96x80", "--budget",
        "128MiB", "-o", tmp_path / "cli.png")
    with volslice.Renderer("128MiB") as r:
        image = r.render(volume, tf="ct-bone", size=SIZE)
    assert_not_blank(image)
    assert np.array_equal(image, read_png(tmp_path / "cli.png"))


def test_a_saved_scene_renders_from_python_as_the_cli_renders_it(tmp_path, cli):
    write_nrrd(tmp_path / "ball.nrrd", ball_and_noise(dtype=np.uint8))
    scene = {"volume": "ball.nrrd", "tf": "band", "image": [96, 80], "step_voxels": 0.5,
             "camera": {"eye": [0, -150, 40], "target": [0, 0, 0], "up": [0, 0, 1], "fov_y_deg": 28},
             "clip": {"plane": [1, 0, 0, -4]}, "shading": {}, "budget": "64MiB"}
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene))
    cli("render", "--scene", path, "-o", tmp_path / "cli.png")
    loaded = volslice.Scene.from_json(path)
    assert loaded.volume.endswith("ball.nrrd") and loaded.budget == 64 << 20
    again = volslice.Scene.from_json(loaded.to_json())
    with volslice.Renderer(loaded.budget) as r:
        image = r.render(scene=loaded)
        assert np.array_equal(r.render(scene=again), image), "to_json lost something"
    assert_not_blank(image)
    assert np.array_equal(image, read_png(tmp_path / "cli.png"))


def test_twenty_renders_leave_the_ledger_empty_after_close_and_agree_with_the_allocator():
    volume = volslice.Volume(ball_and_noise())
    other = volslice.Volume(ball_and_noise(shape=(20, 24, 28)))
    r = volslice.Renderer("64MiB")
    for k in range(20):
        # A new TF every fourth, another volume every fifth: re-plans and a renderer replaced.
        image = r.render(other if k % 5 == 4 else volume, tf="band" if k % 4 == 3 else "ramp",
                         size=(64, 48), azimuth=18 * k)
        assert_not_blank(image, share=0.02)
        report = r.report()
        assert 0 < report["held"] <= report["budget"] == 64 << 20
        assert report["held"] == sum(report["categories"].values())
        assert report["held"] <= report["allocator_allocated"] <= report["allocator_reserved"]
    r.close()
    r.close()  # a second close does nothing
    final = r.report()
    assert final["held"] == 0 and final["allocator_allocated"] == 0, final
    assert final["peak"] > 0
    with pytest.raises(volslice.VolsliceError, match="closed"):
        r.render(volume)


def test_the_budget_minimum_is_a_budget_error_with_the_figure_and_that_figure_renders():
    volume = volslice.Volume(ball_and_noise())
    with pytest.raises(volslice.BudgetError) as refused:
        with volslice.Renderer("64KiB") as r:
            r.render(volume, size=SIZE, tf="ramp")
    minimum = refused.value.minimum_bytes
    assert isinstance(minimum, int) and minimum > 64 << 10
    assert f"({minimum} bytes)" in str(refused.value)
    with volslice.Renderer(minimum) as r:
        assert_not_blank(r.render(volume, size=SIZE, tf="ramp"))
        assert r.report()["peak"] <= minimum
    with pytest.raises(volslice.BudgetError):
        with volslice.Renderer(minimum - 1) as r:
            r.render(volume, size=SIZE, tf="ramp")


def test_the_gil_is_released_while_the_device_renders():
    import time
    volume = volslice.Volume(ball_and_noise(shape=(64, 64, 64)))
    with volslice.Renderer("64MiB") as r:
        kwargs = dict(size=(640, 640), step=0.25, tf="ramp")
        r.render(volume, **kwargs)  # planned and resident before the timing
        started, times = threading.Event(), {}

        def work():
            started.set()
            times["start"] = time.perf_counter()
            r.render(volume, azimuth=30, **kwargs)
            times["end"] = time.perf_counter()

        worker = threading.Thread(target=work)
        worker.start()
        started.wait()
        # Python bytecode here runs during the render only if the render let go of the GIL.
        while "start" not in times:
            pass
        first_step = time.perf_counter()
        worker.join()
    span = times["end"] - times["start"]
    assert span > 0.05, f"the render took {span * 1e3:.0f} ms: too short to tell"
    assert first_step < times["start"] + 0.5 * span, (
        f"the main thread first ran {(first_step - times['start']) * 1e3:.0f} ms into a "
        f"{span * 1e3:.0f} ms render")


def test_two_threads_with_two_renderers_both_finish_with_the_right_images():
    volumes = [volslice.Volume(ball_and_noise(seed=s)) for s in (1, 2)]
    with volslice.Renderer("64MiB") as r:
        expected = [r.render(v, tf="ramp", size=SIZE, azimuth=40 * i)
                    for i, v in enumerate(volumes)]
    results, errors = [None, None], []

    def work(i):
        try:
            with volslice.Renderer("64MiB") as r:
                for _ in range(3):
                    results[i] = r.render(volumes[i], tf="ramp", size=SIZE, azimuth=40 * i)
        except Exception as e:  # reported below, in the test's own thread
            errors.append(e)

    threads = [threading.Thread(target=work, args=(i,)) for i in (0, 1)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not any(t.is_alive() for t in threads), "a render thread hung"
    assert not errors, errors
    for got, want in zip(results, expected):
        assert_not_blank(got)
        assert np.array_equal(got, want)
    assert not np.array_equal(results[0], results[1])


def test_alpha_gives_straight_rgba_that_composites_to_the_rgb_image():
    volume = volslice.Volume(ball_and_noise())
    with volslice.Renderer("64MiB") as r:
        rgb = r.render(volume, tf="ramp", size=SIZE, background=(0.2, 0.3, 0.4))
        rgba = r.render(volume, tf="ramp", size=SIZE, alpha=True)
    assert rgba.shape == (80, 96, 4)
    a = rgba[..., 3:4] / 255.0
    over = rgba[..., :3] / 255.0 * a + (1 - a) * np.array([0.2, 0.3, 0.4])
    assert_not_blank(rgb, background=(51, 76, 102))
    assert np.abs(over * 255 - rgb).max() <= 1.5


def test_a_notebook_shows_the_image_as_the_png_of_its_pixels(tmp_path):
    with volslice.Renderer("64MiB") as r:
        image = r.render(volslice.Volume(ball_and_noise()), size=SIZE)
    assert isinstance(image, np.ndarray) and isinstance(image, volslice.Image)
    png = image._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    image.save(tmp_path / "shown.png")
    assert np.array_equal(read_png(tmp_path / "shown.png"), image)
    assert image[0, 0]._repr_png_() is None


def test_channels_drawn_together_read_in_place_match_a_copied_layout():
    ball = ball_and_noise(dtype=np.uint16)
    stacked = np.stack([ball, ball[::-1].copy()])  # (c, z, y, x): each channel contiguous
    in_place = volslice.Volume(stacked, channel_axis=0)
    assert in_place.channels == 2 and in_place._inner.data_address == stacked.ctypes.data
    with pytest.warns(UserWarning, match="copied once"):
        copied = volslice.Volume(np.ascontiguousarray(np.moveaxis(stacked, 0, -1)), channel_axis=-1)
    with volslice.Renderer("64MiB") as r:
        a = r.render(in_place, size=SIZE)
        b = r.render(copied, size=SIZE)
        one = r.render(volslice.Volume(ball), size=SIZE, tf="ramp")
    assert_not_blank(a)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, one)
