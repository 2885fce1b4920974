"""`granchan animate`: frames, contact-force colouring, the GIF fallback, the CLI."""

import numpy as np
import pytest
from matplotlib import animation
from PIL import Image

from conftest import invoke

from granchan.figures.animate import animate, bead_forces
from granchan.model.config import load_config
from granchan.io.runfile import read_run, write_run
from granchan.simulation import simulate


CHANNEL = """
[geometry]
kind = "hex-channel"
beads = 6
[solver]
dt = 1e-7
duration = 1e-4
output_every = 50
"""


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    config = load_config(text=CHANNEL, name="channel")
    return write_run(tmp_path_factory.mktemp("runs") / "channel.h5", config, simulate(config))


def test_gif_has_one_frame_per_used_state(run_file, tmp_path):
    run = read_run(run_file)
    assert len(run.time) == 21  # 1000 steps, a state every 50
    result = animate(run, tmp_path / "wave.gif", every=2, dpi=40, width=4.0)
    assert result.frames == 11 and not result.fallback
    with Image.open(result.path) as gif:
        assert gif.n_frames == 11
        assert gif.size[0] == 160  # 4 in at 40 dpi


def test_mp4_without_ffmpeg_falls_back_to_gif(run_file, tmp_path, monkeypatch):
    monkeypatch.setattr(animation.writers, "is_available", lambda name: False)
    result = animate(read_run(run_file), tmp_path / "wave.mp4", every=5, dpi=30,
                     color_by="speed")
    assert result.fallback and result.path == tmp_path / "wave.gif"
    with Image.open(result.path) as gif:
        assert gif.n_frames == 5


def test_bead_forces_are_the_hertz_forces_of_touching_pairs(run_file):
    run = read_run(run_file)
    frames = np.array([0, 6, 12, 20])
    force = bead_forces(run, frames)
    radius, hertz = run.radius[0], np.sqrt(2 * run.radius[0]) * 210e9 / (3 * (1 - 0.27**2))
    for row, k in enumerate(frames):
        expected = np.zeros(len(run.radius))
        for i in range(len(run.radius)):  # brute force over all pairs
            for j in range(i + 1, len(run.radius)):
                overlap = 2 * radius - np.linalg.norm(run.position[k, i] - run.position[k, j])
                if overlap > 0:
                    f = hertz * overlap**1.5
                    expected[i], expected[j] = max(expected[i], f), max(expected[j], f)
        np.testing.assert_allclose(force[row], expected, rtol=1e-12)
    assert force[0].max() < 1e-9 and force[1:].max() > 10.0  # barely touching at t = 0


def test_animate_command(run_file, tmp_path):
    out = invoke("animate", str(run_file), "-o", str(tmp_path / "w.gif"),
                 "--every", "10", "--dpi", "30")
    assert out.exit_code == 0, out.output
    said = " ".join(out.output.split())  # (rich wraps a long path's line)
    assert "3 frames" in said and (tmp_path / "w.gif").stat().st_size > 0
    for args, message in ((["--color", "spin"], "--color"), (["-o", str(tmp_path / "w.avi")],
                                                              ".mp4 or .gif")):
        bad = invoke(*["animate", str(run_file)] + args)
        assert bad.exit_code == 2 and message in bad.output and "Traceback" not in bad.output
    missing = invoke("animate", str(tmp_path / "none.h5"))
    assert missing.exit_code == 2 and "no such run file" in missing.output


def test_a_3d_run_is_animated_as_seen_from_z(tmp_path):
    """A small FCC crystal: the frames are the beads' x-y projection, the struck ones
    coloured (the force map of a 3D run is its 3D contact forces)."""
    config = load_config(text='[geometry]\nkind = "fcc"\ndimension = 3\ncells = [2, 1, 1]\n'
                         "[solver]\nduration = 4e-5\noutput_every = 100\n", name="fcc")
    path = simulate(config).save(tmp_path / "fcc.h5")
    run = read_run(path)
    assert run.position.shape[-1] == 3
    assert bead_forces(run)[-1].max() > 1.0  # 3D contacts found (a k-d tree in 3D)
    movie = animate(run, tmp_path / "fcc.gif", dpi=30, width=3.0)
    with Image.open(movie.path) as image:
        assert image.n_frames == len(run.time)
