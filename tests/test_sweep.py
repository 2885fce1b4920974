"""granchan sweep: points, run files identical to one-by-one runs, resume, failures, Ctrl-C."""

import csv
from pathlib import Path

import h5py
import numpy as np
import pytest

from conftest import invoke, sigint_default

from granchan.cli.run import run_experiment
from granchan.errors import ConfigError, InputError
from granchan.kernels.dem import ENERGY_TERMS
from granchan.model.config import load_config, parse_override
from granchan.batch.groups import group_tasks
from granchan.batch.sweep import (Axis, SweepInterrupted, parse_vary, plan_sweep, point_file_name,
                                  run_sweep, sweep_points)

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "hex121.toml"
SHORT = ["solver.duration=2e-4", "solver.dt=1e-7"]
VARY = ["striker.velocity=0.5,1", "contact.friction=0.05,0.2"]
POINTS = [(0.5, 0.05), (0.5, 0.2), (1, 0.05), (1, 0.2)]


# --------------------------------------------------------------------------
# --vary and the points
# --------------------------------------------------------------------------
@pytest.mark.parametrize("text, key, values", [
    ("striker.velocity=0.1,0.5,1", "striker.velocity", (0.1, 0.5, 1)),
    ("contact.friction=0.05:0.2:4", "contact.friction", (0.05, 0.1, 0.15, 0.2)),
    ("geometry.beads=3:12:4", "geometry.beads", (3, 6, 9, 12)),
    ('contact.torque_arm="paper",exact', "contact.torque_arm", ("paper", "exact")),
    ("sensors.beads=[1, 4],[7]", "sensors.beads", ([1, 4], [7])),
    ("contact.tangential=true,false", "contact.tangential", (True, False)),
])
def test_parse_vary(text, key, values):
    axis = parse_vary(text)
    assert axis.key == key
    assert axis.values == pytest.approx(values) if key == "contact.friction" else \
        axis.values == values


@pytest.mark.parametrize("text, message", [
    ("striker.speed=1,2", "--vary striker.speed: unknown key 'speed' in [striker]"),
    ("strike.velocity=1", "--vary strike.velocity: unknown section [strike]"),
    ("striker.velocity", "expected section.key=v1,v2,... or section.key=lo:hi:n"),
    ("striker.velocity=0:1:0", "lo:hi:n needs a whole number n >= 1, got 0"),
    ("striker.velocity=0:1:2.5", "lo:hi:n needs a whole number n >= 1, got 2.5"),
    ("striker.velocity=a:1:2", "expected a number, got 'a'"),
    ("striker.velocity=1,,2", "an empty value between commas"),
    ("striker.velocity=1:2", "striker.velocity=1:2: expected lo:hi:n, three numbers (n values "
                             "from lo to hi, e.g. 1:2:5), or v1,v2,..."),
    ("striker.velocity=1:2:3:4", "expected lo:hi:n, three numbers"),
    ("striker.velocity=0.5:1:", "expected lo:hi:n, three numbers"),
    ("striker.velocity=3,1:2", "expected lo:hi:n, three numbers .*; got '1:2'"),
])
def test_bad_vary_is_a_one_line_error(text, message):
    with pytest.raises(ConfigError, match=message.replace("[", r"\[").replace("]", r"\]")
                       .replace("(", r"\(").replace(")", r"\)")):
        parse_vary(text)


def test_a_quoted_value_with_a_colon_is_a_string():
    assert parse_vary('output.path="runs/a:b.h5",x').values == ("runs/a:b.h5", "x")


def test_a_malformed_vary_is_refused_before_any_point_runs(tmp_path):
    folder = tmp_path / "sweep"
    result = invoke("sweep", CONFIG, "--vary", "contact.friction=0.1,0.2", "--vary",
                    "striker.velocity=1:2", "-o", folder, "-q")
    assert result.exit_code == 2
    [line] = result.stderr.strip().splitlines()
    assert line.startswith("granchan: error: --vary striker.velocity=1:2: expected lo:hi:n")
    assert "Traceback" not in result.output and not folder.exists()


def test_points_are_a_product_or_a_zip():
    a, b = Axis("striker.velocity", (1, 2)), Axis("contact.friction", (0.1, 0.2))
    assert sweep_points([a, b]) == [
        {"striker.velocity": 1, "contact.friction": 0.1},
        {"striker.velocity": 1, "contact.friction": 0.2},
        {"striker.velocity": 2, "contact.friction": 0.1},
        {"striker.velocity": 2, "contact.friction": 0.2}]
    assert sweep_points([a, b], zip_=True) == [
        {"striker.velocity": 1, "contact.friction": 0.1},
        {"striker.velocity": 2, "contact.friction": 0.2}]
    with pytest.raises(ConfigError, match="--zip: every --vary needs the same number"):
        sweep_points([a, Axis("contact.friction", (0.1,))], zip_=True)
    with pytest.raises(ConfigError, match="--vary striker.velocity: the same key is varied"):
        sweep_points([a, a])
    assert point_file_name("hex121", 3, {"striker.velocity": 0.5, "contact.torque_arm": "a/b"}) \
        == "hex121_0003_velocity=0.5_torque_arm=a-b.h5"


# --------------------------------------------------------------------------
# Sweeps against one-by-one runs
# --------------------------------------------------------------------------
def datasets(path):
    """{name: array} of every dataset and {name: value} of the attrs but 'created'."""
    data = {}
    with h5py.File(path) as f:
        f.visititems(lambda name, obj: data.__setitem__(name, obj[()])
                     if isinstance(obj, h5py.Dataset) else None)
        attrs = {k: v for k, v in f.attrs.items() if k != "created"}
    return data, attrs


def assert_same_run(a, b):
    (data_a, attrs_a), (data_b, attrs_b) = datasets(a), datasets(b)
    assert data_a.keys() == data_b.keys()
    for name in data_a:
        assert data_a[name].dtype == data_b[name].dtype, name
        assert np.array_equal(data_a[name], data_b[name]), name
    assert attrs_a.keys() == attrs_b.keys()
    for key in attrs_a:
        assert np.array_equal(attrs_a[key], attrs_b[key]), key


@pytest.fixture(scope="module")
def one_by_one(tmp_path_factory):
    """The four points run one at a time, as `granchan run --set ...` would."""
    folder = tmp_path_factory.mktemp("one-by-one")
    paths = []
    for index, (velocity, friction) in enumerate(POINTS):
        path = folder / f"{index}.h5"
        run_experiment(CONFIG, path, SHORT + [f"striker.velocity={velocity}",
                                              f"contact.friction={friction}"])
        paths.append(path)
    return paths


def read_index(folder):
    with open(folder / "index.csv", newline="") as f:
        return list(csv.DictReader(f))


def test_sweep_on_two_workers_equals_one_by_one_runs(tmp_path, one_by_one):
    result = run_sweep(CONFIG, VARY, overrides=SHORT, output_dir=tmp_path, workers=2)
    assert [p.status for p in result.points] == ["complete"] * 4
    assert [tuple(p.values.values()) for p in result.points] == POINTS
    for point, reference in zip(result.points, one_by_one):
        assert_same_run(point.output, reference)
    rows = read_index(tmp_path)
    assert [(float(r["striker.velocity"]), float(r["contact.friction"])) for r in rows] == POINTS
    assert all(r["status"] == "complete" and (tmp_path / r["output"]).exists() for r in rows)
    assert float(rows[2]["peak_force_first"]) > float(rows[0]["peak_force_first"]) > 100
    shares = [k for k in rows[0] if k.startswith("share_")]
    assert len(shares) == len(ENERGY_TERMS) and float(rows[0]["closure_error"]) < 1e-6


def test_sweep_on_a_dask_cluster_equals_one_by_one_runs(tmp_path, one_by_one):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  dashboard_address=None) as cluster:
        result = run_sweep(CONFIG, VARY, overrides=SHORT, output_dir=tmp_path,
                           scheduler=cluster.scheduler_address)
    assert [p.status for p in result.points] == ["complete"] * 4
    for point, reference in zip(result.points, one_by_one):
        assert_same_run(point.output, reference)


def test_resume_skips_finished_points(tmp_path):
    first = run_sweep(CONFIG, VARY, overrides=SHORT, output_dir=tmp_path, workers=1)
    stamps = {p.output: p.output.stat().st_mtime_ns for p in first.points}
    again = run_sweep(CONFIG, VARY, overrides=SHORT, output_dir=tmp_path, workers=1)
    assert [p.status for p in again.points] == ["resumed"] * 4
    assert {p.output: p.output.stat().st_mtime_ns for p in again.points} == stamps
    assert again.points[1].summary == first.points[1].summary
    # a missing file and one that is not complete are run again; the rest is kept
    first.points[1].output.unlink()
    with h5py.File(first.points[2].output, "r+") as f:
        f.attrs["status"] = "unstable"
    third = run_sweep(CONFIG, VARY, overrides=SHORT, output_dir=tmp_path, workers=1)
    assert [p.status for p in third.points] == ["resumed", "complete", "complete", "resumed"]
    # a changed --set is a different experiment: the CLI refuses to replace its files,
    # before anything runs, unless told to
    changed = SHORT + ["contact.rotational_damping=0.05"]
    with pytest.raises(InputError, match=r"^.*_0000_.*: holds a run of another config "
                       r"\(contact.rotational_damping = .* -> 0.05\) \(and 3 more point "
                       r"files\); choose another folder with -o DIR, or replace them with "
                       r"--overwrite$"):
        run_sweep(CONFIG, VARY, overrides=changed, output_dir=tmp_path, workers=1,
                  overwrite=False)
    assert {p.output: p.output.stat().st_mtime_ns for p in first.points[:1]} == \
        {first.points[0].output: stamps[first.points[0].output]}
    # and replaces them, nothing resumed, when told to (the Python default)
    fourth = run_sweep(CONFIG, VARY, overrides=SHORT + ["contact.rotational_damping=0.05"],
                       output_dir=tmp_path, workers=1)
    assert all(p.status == "complete" for p in fourth.points)


def test_an_invalid_point_fails_alone_with_a_clear_message(tmp_path):
    result = invoke("sweep", str(CONFIG), "--vary", "contact.friction=0.1,-1,0.2",
                    *sum((["--set", s] for s in SHORT), []), "-o", str(tmp_path),
                    "--workers", "1")
    assert result.exit_code == 2, result.output
    assert ("point 1 (contact.friction=-1): --vary contact.friction: expected a value >= 0, "
            "got -1") in result.stderr
    rows = read_index(tmp_path)
    assert [r["status"] for r in rows] == ["complete", "failed", "complete"]
    assert "expected a value >= 0, got -1" in rows[1]["message"]
    assert not (tmp_path / rows[1]["output"]).exists()
    assert "1 of 3 points did not complete" in result.stderr


def test_cli_zip_sweep(tmp_path):
    result = invoke("sweep", str(CONFIG), "--zip", "-q", "-o", str(tmp_path),
                    "--vary", "striker.velocity=0.5,1",
                    "--vary", "contact.friction=0.1:0.2:2",
                    *sum((["--set", s] for s in SHORT), []), "--workers", "1")
    assert result.exit_code == 0, result.output
    rows = read_index(tmp_path)
    assert [(r["striker.velocity"], r["contact.friction"]) for r in rows] == \
        [("0.5", "0.1"), ("1", "0.2")]


def test_set_and_vary_of_one_key_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="--vary striker.velocity: also given with --set"):
        run_sweep(CONFIG, ["striker.velocity=1,2"], overrides=["striker.velocity=3"],
                  output_dir=tmp_path)
    with pytest.raises(ConfigError, match="--vary: give at least one"):
        run_sweep(CONFIG, [], output_dir=tmp_path)


def test_ctrl_c_stops_cleanly_and_the_sweep_resumes(tmp_path):
    vary = ["striker.velocity=0.5,0.6,0.7,0.8,0.9,1.0"]

    def interrupt(point, done, total):
        if point.status == "complete":
            raise KeyboardInterrupt

    with pytest.raises(SweepInterrupted) as stop:
        run_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path, workers=2,
                  progress=interrupt)
    statuses = [p.status for p in stop.value.result.points]
    assert statuses.count("complete") >= 1 and "interrupted" in statuses
    assert not list(tmp_path.glob(".*.tmp"))  # no half-written file
    rows = read_index(tmp_path)
    assert [r["status"] for r in rows] == statuses
    for point in stop.value.result.points:  # every run file there is whole
        if point.output.exists():
            with h5py.File(point.output) as f:
                assert f.attrs["status"] == "complete"
    resumed = run_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path, workers=1)
    assert all(p.ok for p in resumed.points)
    assert sum(p.status == "resumed" for p in resumed.points) >= statuses.count("complete")


def test_grid_values_and_names_keep_the_grid_digits():
    axis = parse_vary("striker.velocity=0.5:2:8")      # step 0.2142857...
    assert axis.values == (0.5, 0.714, 0.929, 1.143, 1.357, 1.571, 1.786, 2.0)
    name = point_file_name("hex121", 5, {"striker.velocity": axis.values[5]})
    assert name == "hex121_0005_velocity=1.571.h5"
    fine = parse_vary("contact.friction=0.001:0.002:3")
    assert fine.values == (0.001, 0.0015, 0.002)
    # three significant digits of the step: distinct values stay distinct
    dense = parse_vary("striker.velocity=1:1.001:11")
    assert len(set(dense.values)) == 11


@pytest.mark.parametrize("signum, code", [(2, 130), (15, 143)])  # SIGINT, SIGTERM
def test_ctrl_c_or_sigterm_on_a_sweep_process_writes_nothing_after_it_returns(tmp_path, signum,
                                                                               code):
    """A real ``granchan sweep`` on 2 workers, its process group sent SIGINT (as a
    terminal's Ctrl-C) or SIGTERM (as SLURM at the time limit) once a point is done:
    exit 130 or 143 within seconds with one line, no file appears afterwards, index.csv
    and the files agree, and the same command resumes to the same numbers."""
    import os
    import subprocess
    import sys
    import time

    root = Path(__file__).resolve().parents[1]
    env = dict(os.environ, PYTHONPATH=str(root))
    fixed = ["solver.duration=4e-3", "solver.dt=1e-7", "output.xdmf=false"]
    command = [sys.executable, "-m", "granchan", "sweep", str(CONFIG), "--vary",
               "striker.velocity=0.5,0.6,0.7,0.8,0.9", *(a for s in fixed for a in ("--set", s)),
               "-o", str(tmp_path), "--workers", "2", "-q"]
    child = subprocess.Popen(command, env=env, start_new_session=True,
                             stderr=subprocess.PIPE, text=True, preexec_fn=sigint_default)
    deadline = time.monotonic() + 180
    while not list(tmp_path.glob("*.h5")) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert child.poll() is None, "the sweep ended before it could be interrupted"
    sent = time.monotonic()
    os.killpg(child.pid, signum)
    _, stderr = child.communicate(timeout=60)
    stopped = time.monotonic() - sent
    assert child.returncode == code, stderr
    assert stopped < 15, stopped
    # one line from granchan, no traceback (a stray line of a killed worker's runtime, as
    # seen once on a loaded machine, is not granchan's to print)
    [line] = [text for text in stderr.strip().splitlines() if text.startswith("granchan:")]
    assert "Traceback" not in stderr, stderr
    assert ("terminated (SIGTERM): " if code == 143 else "interrupted: ") in line
    assert "run the same command again to resume" in line
    assert not list(tmp_path.glob(".*.tmp"))  # no half-written file
    files = sorted(p.name for p in tmp_path.iterdir())
    time.sleep(3)
    assert sorted(p.name for p in tmp_path.iterdir()) == files  # nothing after the return
    rows = read_index(tmp_path)
    assert "interrupted" in [r["status"] for r in rows]
    for row in rows:  # index.csv and the files agree
        assert (tmp_path / row["output"]).exists() == (row["status"] == "complete"), row
    again = subprocess.run(command, env=env, timeout=300, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr
    rows = read_index(tmp_path)
    assert all(r["status"] in ("complete", "resumed") for r in rows)
    alone = tmp_path / "alone" / "last.h5"  # the last point, run in one piece
    run_experiment(CONFIG, alone, [*fixed, "striker.velocity=0.9"])
    assert_same_run(tmp_path / rows[-1]["output"], alone)


def test_a_sweep_says_in_one_line_which_points_run_one_by_one(tmp_path):
    args = ["sweep", CONFIG, "--vary", "striker.velocity=0.5,0.6", "--set",
            "solver.duration=2e-6", "-o", tmp_path / "sweep", "--workers", "1"]
    result = invoke(*args)
    assert result.exit_code == 0, result.output
    assert ("2 of 2 points run one by one: fewer than 8 points share their packing and "
            "solver settings (a batch is at least 8 wide)") in result.stderr.splitlines()
    assert invoke(*args, "-q").stderr == ""  # -q: quiet


def test_points_that_share_a_topology_run_as_one_batch_with_the_same_files(tmp_path):
    vary = ["striker.velocity=0.5:1.2:8"]
    plan = plan_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path / "sweep")[3]
    tasks = [task for _, task in plan]
    assert [len(group) for group in group_tasks(tasks)] == [8]  # one simulate_many batch
    assert [len(group) for group in group_tasks(tasks, workers=2)] == [8]  # (>= 8 wide)
    assert [len(group) for group in group_tasks(tasks[:7])] == [1] * 7  # too few: alone
    result = run_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path / "sweep", workers=1)
    assert [p.status for p in result.points] == ["complete"] * 8
    for point in result.points:
        alone = tmp_path / f"alone-{point.index}.h5"
        velocity = point.values["striker.velocity"]
        run_experiment(CONFIG, alone, SHORT + [f"striker.velocity={velocity}"])
        assert_same_run(point.output, alone)


def test_the_sweep_says_its_total_before_any_point_finishes(tmp_path):
    # (a batched sweep finishes its points together at the end: the bar needs the total
    # from the plan, not from the first finished point)
    from granchan.batch.sweep import run_sweep

    calls = []
    run_sweep(CONFIG, ["striker.velocity=0.5,0.6,0.7"], overrides=["solver.duration=2e-5"],
              output_dir=tmp_path, workers=1,
              on_plan=lambda done, total: calls.append(("planned", done, total)),
              progress=lambda point, done, total: calls.append(("point", done, total)))
    assert calls[0] == ("planned", 0, 3)
    assert [c for c in calls if c[0] == "point"][-1] == ("point", 3, 3)
    again = []
    run_sweep(CONFIG, ["striker.velocity=0.5,0.6,0.7"], overrides=["solver.duration=2e-5"],
              output_dir=tmp_path, workers=1, on_plan=lambda d, t: again.append((d, t)))
    assert again == [(3, 3)]  # every point resumed


def test_ctrl_c_in_a_batch_keeps_it_and_the_rerun_continues_it(tmp_path, sigint_raises):
    """A real SIGINT while a batch of 8 points runs in this process (--workers 1): the
    batch stops at its next chunk boundary with a checkpoint, the sweep is interrupted,
    and the same sweep again continues the batch (the bar starting part way) and writes
    the files of a sweep never stopped."""
    import signal

    from granchan.io.checkpoint import BatchCheckpoints

    vary = ["striker.velocity=0.5:1.2:8"]
    whole = run_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path / "whole", workers=1)
    sent = []

    def ctrl_c(done, total):
        if done > 2 and not sent:  # a third of the way through the batch
            sent.append(done)
            signal.raise_signal(signal.SIGINT)

    with pytest.raises(SweepInterrupted) as stop:
        run_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path / "cut", workers=1,
                  partial=ctrl_c)
    assert [p.status for p in stop.value.result.points] == ["interrupted"] * 8
    assert len(BatchCheckpoints(tmp_path / "cut").held()) == 1
    seen = []
    again = run_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path / "cut", workers=1,
                      partial=lambda done, total: seen.append(done))
    assert [p.status for p in again.points] == ["complete"] * 8
    assert seen[0] > 2 and not BatchCheckpoints(tmp_path / "cut").held()
    # a checkpoint no batch of the folder's points continues (another split of them) is
    # removed once every point is complete
    stale = tmp_path / "cut" / ".batch-0123456789abcdef01234567.checkpoint"
    stale.write_bytes(b"")
    run_sweep(CONFIG, vary, overrides=SHORT, output_dir=tmp_path / "cut", workers=1)
    assert not stale.exists()
    for a, b in zip(whole.points, again.points):
        assert_same_run(a.output, b.output)


def test_a_batch_in_a_worker_process_reports_its_progress(tmp_path):
    """--workers 2: the batch of 8 runs in a worker process, which sends the parent its
    points done (by their share of steps) after each chunk, so the bar moves before the
    batch finishes."""
    seen, clock = [], []
    run_sweep(CONFIG, ["striker.velocity=0.5:1.2:8"], overrides=SHORT, output_dir=tmp_path,
              workers=2, partial=lambda done, total: seen.append((done, total)),
              simulated=lambda seconds, total: clock.append((seconds, total)))
    assert seen and all(total == 8 for _, total in seen)
    fractions = [done for done, _ in seen]
    assert any(0 < f < 8 for f in fractions) and fractions == sorted(fractions)
    # and the simulated time: the 8 points' durations in all, reached at the end, moving
    # with the batch's steps before it (the same share of it as the points count)
    duration = load_config(CONFIG, dict(parse_override(o) for o in SHORT)).solver.duration
    assert all(total == pytest.approx(8 * duration) for _, total in clock)
    times = [seconds for seconds, _ in clock]
    assert times == sorted(times) and times[-1] == pytest.approx(8 * duration)
    assert any(0 < t < 8 * duration for t in times)
    running = [t for t in times if 0 < t < 8 * duration]
    assert min(running) / (8 * duration) == pytest.approx(min(f for f in fractions if f > 0) / 8)


def test_a_batched_sweep_builds_each_packing_once(tmp_path, monkeypatch):
    """The plan builds and precompresses each point's packing to group the points; the
    batch then runs on those (here, --workers 1, in this process: counted)."""
    import granchan.ensemble as ensemble
    import granchan.model.geometry as geometry

    calls = []
    build = geometry.build_packing
    counted = lambda c: calls.append(1) or build(c)  # noqa: E731
    monkeypatch.setattr(geometry, "build_packing", counted)  # (the plan's)
    monkeypatch.setattr(ensemble, "build_packing", counted)  # (the batch's)
    result = run_sweep(CONFIG, ["striker.velocity=0.5:1.2:8"], overrides=SHORT,
                       output_dir=tmp_path, workers=1)
    assert [p.status for p in result.points] == ["complete"] * 8
    assert len(calls) == 8
