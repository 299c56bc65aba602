"""render_many and `render --jobs`: scenes rendered in worker processes, each with its own EGL context, give the
images of serial rendering, in the jobs' order."""

import functools
import multiprocessing
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import pytest
import trimesh
from PIL import Image

import sline_widget as sw
from sline_widget.cli import main


def ball_scene(radius: float, gamma: float) -> sw.Scene:
    scene = sw.Scene()
    scene.add(trimesh.creation.icosphere(2, radius=radius), name="ball", gamma=gamma)
    return scene


@pytest.fixture(scope="module")
def jobs():
    protease = sw.examples.protease()
    return [
        {"scene": protease, "width": 72, "height": 54},
        {"scene": sw.examples.protease, "width": 40, "height": 64, "transparent": True},  # built in the worker
        {"scene": ball_scene(1.0, 5.0), "width": 48, "height": 48},
        {"scene": functools.partial(ball_scene, 2.0, 3.5), "width": 56, "height": 30},
    ]


@pytest.fixture(scope="module")
def serial(jobs):
    return [
        sw.render(**{**job, "scene": job["scene"] if isinstance(job["scene"], sw.Scene) else job["scene"]()})
        for job in jobs
    ]


@pytest.fixture(scope="module")
def pool():
    with ProcessPoolExecutor(2, mp_context=multiprocessing.get_context("spawn")) as executor:
        yield executor


def assert_same(images, serial):
    assert [i.shape for i in images] == [s.shape for s in serial]  # in the jobs' order
    for image, expected in zip(images, serial):
        assert image.std() > 5
        np.testing.assert_array_equal(image, expected)


def test_a_process_pool_gives_the_serial_images_in_order(jobs, serial, pool):
    assert_same(list(sw.render_many(jobs, executor=pool)), serial)


def test_the_default_pool_reads_a_generator_of_jobs(jobs, serial):
    assert_same(list(sw.render_many((job for job in jobs[2:]), workers=2, progress=False)), serial[2:])


@pytest.mark.filterwarnings("ignore:Sending large graph:UserWarning")  # a scene travels with its meshes
def test_a_dask_cluster_gives_the_serial_images(jobs, serial):
    distributed = pytest.importorskip("distributed")
    with (
        distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster,
        distributed.Client(cluster) as client,
    ):
        images = list(sw.render_many(jobs, executor=client.get_executor()))
    assert_same(images, serial)


def test_a_scene_watched_by_a_widget_still_travels(pool):
    scene = ball_scene(1.0, 3.0)
    sw.SlineWidget(scene)  # its callbacks stay in this process
    (image,) = sw.render_many([{"scene": scene, "width": 32, "height": 32}], executor=pool)
    np.testing.assert_array_equal(image, sw.render(scene, 32, 32))


@pytest.mark.parametrize(
    "job, message",
    [
        ("not a job", "job 0: a job is a dict"),
        ({"scene": None}, "job 0: scene must be a sline_widget.Scene or a function"),
        ({"scene": "ball.obj", "width": 8}, "job 0: scene must be"),
        ({"scene": sw.Scene(), "colour": "red"}, "job 0: unknown argument(s) ['colour']"),
    ],
)
def test_bad_jobs_are_named(job, message, pool):
    with pytest.raises(ValueError) as e:
        list(sw.render_many([job], executor=pool))
    assert message in str(e.value)


def test_a_failing_job_says_which(pool):
    jobs = [
        {"scene": ball_scene(1.0, 2.0), "width": 16, "height": 16},
        {"scene": ball_scene(1.0, 2.0), "width": 0, "height": 16},
    ]
    images = sw.render_many(jobs, executor=pool)
    assert next(images).shape == (16, 16, 4)
    with pytest.raises(ValueError, match=r"job 1: .*width"):
        next(images)


def test_workers_must_be_a_count():
    with pytest.raises(ValueError, match="workers must be a whole number"):
        sw.render_many([], workers=0)


def test_cli_jobs_renders_each_input_into_the_folder(tmp_path, capsys):
    inputs = []
    for i, radius in enumerate((1.0, 2.0, 3.0)):
        inputs.append(tmp_path / f"ball{i}.obj")
        trimesh.creation.icosphere(2, radius=radius).export(inputs[-1])
    out = tmp_path / "figures"
    out.mkdir()
    args = ["--size", "60x40", "--gamma", "*=2", "--view", "30,10"]
    assert main(["render", *map(str, inputs), "-o", str(out), "--jobs", "2", *args]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines == [f"wrote {out / f'ball{i}.png'} (60x40, 1 structures)" for i in range(3)]
    for path in inputs:
        assert main(["render", str(path), "-o", str(tmp_path / "serial.png"), *args]) == 0
        with Image.open(out / f"{path.stem}.png") as parallel, Image.open(tmp_path / "serial.png") as serial:
            assert "gamma" in parallel.text["sline-widget-scene"]
            np.testing.assert_array_equal(np.asarray(parallel), np.asarray(serial))


@pytest.mark.parametrize(
    "args, message",
    [
        (["-o", "{tmp}/missing", "--jobs", "2"], "with --jobs, -o is the folder"),
        (["-o", "{tmp}", "--jobs", "2", "--gamma", "nobody=1"], "ball.obj: no structure or group named 'nobody'"),
    ],
)
def test_cli_jobs_errors(tmp_path, capsys, args, message):
    trimesh.creation.icosphere(1).export(tmp_path / "ball.obj")
    assert main(["render", str(tmp_path / "ball.obj"), *[a.replace("{tmp}", str(tmp_path)) for a in args]]) == 1
    assert message in capsys.readouterr().err
