"""simulate_many (granchan.ensemble): batches of runs that share a packing topology."""

import inspect
import platform
import re

import numpy as np
import pytest

from granchan.kernels import _jit, lane_law
from granchan.model.config import load_config
from granchan.ensemble import simulate_many
from granchan.simulation import simulate

from conftest import WIDE_PACKING

# hex packing with an end wall and a fast striker: sliding contacts, wall
# contacts, contacts that open, and contact-list rebuilds
WIDE = WIDE_PACKING.replace("output_every = 100", "output_every = 50")

MEMBERS = [
    [],
    ["contact.friction=0.3", "contact.wall_friction=0.05"],
    ["contact.axial_damping=0.02", "contact.torque_arm=paper"],
    ["striker.velocity=4.0", "contact.tangential=false"],
    ["contact.rotational_damping=0.0", "contact.wall_tangential_stiffness=mindlin"],
]

FIELDS = ("time", "position", "velocity", "angle", "omega", "sensor_time", "sensor_force")


def configs(members=MEMBERS, extra=()):
    return [load_config(text=WIDE, overrides=list(m) + list(extra)) for m in members]


def assert_same_run(alone, batched):
    assert batched.status == alone.status and batched.message == alone.message
    assert batched.steps == alone.steps and batched.rebuilds == alone.rebuilds
    for name in FIELDS:
        assert np.array_equal(getattr(alone, name), getattr(batched, name)), name
    for term, series in alone.energy.items():
        assert np.array_equal(series, batched.energy[term]), term
    assert batched.initial_energy == alone.initial_energy
    assert batched.max_overlap_ratio == alone.max_overlap_ratio
    assert batched.extras == alone.extras


@pytest.mark.parametrize("threads", [1, 2])
def test_each_member_is_its_single_run_bit_for_bit(threads):
    runs = configs()
    batched = simulate_many(runs, threads=threads)
    alone = [simulate(c) for c in runs]
    assert sum(r.rebuilds for r in alone) > 0  # the shared lists were rebuilt too
    for single, member in zip(alone, batched):
        assert single.complete
        assert_same_run(single, member)


@pytest.mark.parametrize("integrator", ["rk4", "verlet"])
def test_members_of_other_masses_share_a_batch_bit_for_bit(monkeypatch, integrator):
    """Masses and inertias are each lane's own: members of other bead masses (a material's
    density) run in one batch, each its single run bit for bit."""
    runs = configs([[], ["material.mass=0.02"], ["material.mass=0.05", "contact.friction=0.3"]],
                   [f"solver.integrator={integrator}"])
    assert len({float(r.resolved["material"]["mass"]) for r in runs}) == 3
    alone = [simulate(c) for c in runs]
    monkeypatch.setattr("granchan.ensemble.simulate", lambda *a, **k: pytest.fail("alone"))
    batched = simulate_many(runs)
    assert len({r.steps for r in alone}) == 1 and alone[0].complete
    assert not np.array_equal(alone[0].velocity, alone[1].velocity)  # (the masses matter)
    for single, member in zip(alone, batched):
        assert_same_run(single, member)


@pytest.mark.parametrize("integrator", ["rk4", "verlet"])
def test_a_disorder_ensemble_shares_a_batch_bit_for_bit(monkeypatch, integrator):
    """Radii are each lane's own (and each lane's skin, from its radii): members of one
    disordered chain with other seeds (other radii and gaps), and of another bead size,
    run in one batch, each its single run bit for bit."""
    extra = ["solver.duration=3e-3", "striker.velocity=5.0", f"solver.integrator={integrator}"]
    chain = "configs/disordered-chain.toml"
    runs = [load_config(chain, overrides=[f"geometry.seed={seed}"] + extra)
            for seed in (1, 2, 3)]
    runs.append(load_config(chain, overrides=["geometry.seed=1", "material.radius=0.008"]
                            + extra))
    alone = [simulate(c) for c in runs]
    radii = [r.packing.radius for r in alone]
    assert not np.array_equal(radii[0], radii[1]) and radii[3].max() < radii[0].min()
    monkeypatch.setattr("granchan.ensemble.simulate", lambda *a, **k: pytest.fail("alone"))
    batched = simulate_many(runs)
    assert all(r.complete for r in alone) and max(r.rebuilds for r in alone) > 0
    for single, member in zip(alone, batched):
        assert_same_run(single, member)


def test_an_unstable_member_stops_alone():
    # a far too fast striker overlaps beyond the limit; the others finish
    runs = configs([[], ["striker.velocity=400.0"], ["contact.friction=0.2"]])
    batched = simulate_many(runs)
    alone = [simulate(c) for c in runs]
    assert [r.status for r in batched] == ["complete", "unstable", "complete"]
    assert batched[1].steps < batched[0].steps
    for single, member in zip(alone, batched):
        assert_same_run(single, member)


def test_configs_that_cannot_share_a_kernel_run_alone():
    runs = configs([[], ["solver.integrator=verlet"], ["geometry.columns=6"], []])
    batched = simulate_many(runs)
    assert batched[1].extras["integrator"] == "verlet"
    for config, member in zip(runs, batched):
        assert_same_run(simulate(config), member)


THORNTON_ARRAYS = ("history", "yield_overlap", "yield_force", "plastic_slope", "recovery")


MIDSTEP_ARRAYS = ("hvx", "hvy", "homega", "before")


def lane_arguments(function, lanes=8, rows=4, thornton=False, verlet=False):
    """Arguments of the types granchan.ensemble passes to a kernels.lane_law loop (a Hertz
    batch's: None for Thornton's arrays; an RK4 batch's: None for the mid-step's)."""
    made = []
    for name in inspect.signature(function).parameters:
        if name in THORNTON_ARRAYS and not thornton or name in MIDSTEP_ARRAYS and not verlet:
            made.append(None)
        elif name == "mid_dt":
            made.append(1e-7 if verlet else 0.0)
        elif name in ("lo", "hi", "truncate"):
            made.append(lanes if name == "hi" else 0)
        elif name in ("coulomb_total", "exact_arm"):
            made.append(False)
        elif name in ("pair_i", "pair_j", "wall_of", "wall_particle"):
            made.append(np.zeros(rows, np.int64))
        elif name in ("point", "normal"):
            made.append(np.zeros((rows, 2)))
        elif name == "radius":  # (each lane's own)
            made.append(np.ones((rows, lanes)))
        elif name in ("rate_dn", "rate_dt", "rate_dc", "rate_wk", "rate_pl",
                      "elastic", "spring", "worst", "overlap"):
            made.append(np.ones(max(rows, lanes)))
        else:
            made.append(np.zeros((rows, lanes)))
    return made


@pytest.mark.parametrize("loop, thornton, verlet", [
    ("pairs", False, False), ("pairs", True, False), ("walls", False, False),
    ("walls", True, False), ("pairs", False, True)],  # (Verlet's: its mid-step too)
    ids=["pairs-hertz", "pairs-thornton", "walls-hertz", "walls-thornton", "pairs-verlet"])
def test_the_ensemble_law_compiles_to_packed_sqrt(loop, thornton, verlet):
    flags = ""
    if platform.system() == "Linux":
        with open("/proc/cpuinfo") as cpuinfo:
            flags = cpuinfo.read()
    if " avx" not in flags:
        pytest.skip("this CPU has no AVX")
    # a fresh compile of the same source and flags (Numba disables inspecting cached code)
    kernel = getattr(lane_law, loop)
    fresh = _jit.uncached(kernel)
    fresh(*lane_arguments(kernel, thornton=thornton, verlet=verlet))
    asm = fresh.inspect_asm(fresh.signatures[0])
    packed_sqrt = re.findall(r"vsqrtpd\s+%[yz]mm", asm)
    assert packed_sqrt  # packed sqrt: the law runs lanes in vectors
    assert re.search(r"vdivpd\s+%[yz]mm", asm)
    if thornton:  # a Hertz batch's loop has no Thornton branch (None arguments prune it)
        hertz = _jit.uncached(kernel)
        hertz(*lane_arguments(kernel, verlet=verlet))
        asm = hertz.inspect_asm(hertz.signatures[0])
        assert len(packed_sqrt) > len(re.findall(r"vsqrtpd\s+%[yz]mm", asm))


def test_threads_split_a_group_into_batches_at_whole_lines(monkeypatch):
    from granchan import ensemble
    from granchan.kernels.ensemble import LINE_LANES, chunk_bounds

    for width in (16, 17, 32, 64, 100, 128):
        bounds = chunk_bounds(width, 2)
        assert bounds[0] == 0 and bounds[-1] == width and (np.diff(bounds) > 0).all()
        assert all(b % LINE_LANES == 0 for b in bounds[:-1])
    assert list(chunk_bounds(5, 2)) == [0, 2, 5]  # narrower than two lines: split evenly
    widths = []
    run_batch = ensemble._run_batch
    monkeypatch.setattr(ensemble, "_run_batch", lambda members, **kw: widths.append(
        len(members)) or run_batch(members, **kw))
    runs = configs([[f"striker.velocity={0.5 + 0.1 * k}"] for k in range(17)],
                   ["solver.duration=2e-6"])
    batched = ensemble.simulate_many(runs, threads=2)
    assert sorted(widths) == [8, 9]  # one batch per thread, each its own lists and fields
    for config, member in zip(runs, batched):
        assert_same_run(simulate(config), member)


def test_batch_arrays_share_no_page_and_start_on_different_cache_sets():
    from granchan.kernels.ensemble import PAGE_BYTES, zeros

    blocks = [zeros((3, width)) for width in (1, 8, 17, 64, 600)] + [zeros(5, np.int64)]
    pages = [set(range(b.ctypes.data // PAGE_BYTES,
                       (b.ctypes.data + b.nbytes - 1) // PAGE_BYTES + 1)) for b in blocks]
    for k, own in enumerate(pages):
        for other in pages[k + 1:]:
            assert not own & other  # two threads' batches never share a page
    assert all(b.ctypes.data % 64 == 0 and not b.any() for b in blocks)
    assert len({b.ctypes.data % PAGE_BYTES for b in blocks}) == len(blocks)


# Thornton members: mixed yield pressures and striker speeds in one batch, sliding,
# wall contacts, contacts that open, rebuilds that carry yielded contacts' histories,
# and one member going unstable (a far too fast striker)
PLASTIC = [
    ["material.yield_pressure=1e9"],
    ["material.yield_pressure=3.2e9", "striker.velocity=4.0", "contact.friction=0.3"],
    ["material.yield_pressure=0.5e9", "contact.wall_friction=0.05"],
    ["material.yield_pressure=2e9", "striker.velocity=2.0", "contact.tangential=false"],
    ["material.yield_pressure=1e9", "striker.velocity=400.0"],
]


@pytest.fixture(scope="module")
def plastic_runs():
    runs = configs(PLASTIC, ["contact.normal=thornton"])
    return runs, [simulate(c) for c in runs]


@pytest.mark.parametrize("threads", [1, 2])
def test_thornton_members_are_their_single_runs_bit_for_bit(plastic_runs, threads,
                                                           monkeypatch):
    from granchan import ensemble

    runs, alone = plastic_runs
    carried = []  # the largest history each rebuild carried over (per lane)
    rebuild = ensemble._Batch._rebuild

    def watched(batch):
        if batch.pair_plastic.history.size:
            carried.append(batch.pair_plastic.history.max(axis=0))
        rebuild(batch)

    monkeypatch.setattr(ensemble._Batch, "_rebuild", watched)
    batched = simulate_many(runs, threads=threads)
    assert [r.status for r in alone] == ["complete"] * 4 + ["unstable"]
    assert sum(r.rebuilds for r in alone) > 0 and any((c > 0).any() for c in carried)
    assert all(r.energy["plastic_loss"][-1] > 0 for r in alone)  # every member yields
    for single, member in zip(alone, batched):
        assert_same_run(single, member)


# Verlet members (Hertz and Thornton): the same sliding, walls, opening contacts,
# rebuilds and an unstable member, through the lane-major Verlet loop
VERLET = MEMBERS + [["striker.velocity=400.0"]]


@pytest.mark.parametrize("normal", ["hertz", "thornton"])
@pytest.mark.parametrize("threads", [1, 2])
def test_verlet_members_are_their_single_runs_bit_for_bit(threads, normal):
    plastic = ["contact.normal=thornton", "material.yield_pressure=1e9"] \
        if normal == "thornton" else []
    runs = configs(VERLET, ["solver.integrator=verlet", *plastic])
    batched = simulate_many(runs, threads=threads)
    alone = [simulate(c) for c in runs]
    assert [r.status for r in alone] == ["complete"] * 5 + ["unstable"]
    assert sum(r.rebuilds for r in alone) > 0
    if plastic:
        assert all(r.energy["plastic_loss"][-1] > 0 for r in alone[:5])
    for single, member in zip(alone, batched):
        assert member.extras["integrator"] == "verlet"
        assert_same_run(single, member)


def test_hertz_and_thornton_configs_never_share_a_batch():
    from granchan.ensemble import group_key
    from granchan.model.geometry import build_packing

    hertz, thornton = configs([[], ["contact.normal=thornton", "material.yield_pressure=1e9"]])
    keys = [group_key(c, build_packing(c)) for c in (hertz, thornton)]
    assert None not in keys and keys[0] != keys[1]


def test_members_run_one_by_one_say_so(caplog):
    from granchan.batch.groups import group_tasks_noted, plan_noted

    short = "solver.duration=4e-6"
    runs = configs([[short], [short, "solver.integrator=verlet"], ["solver.duration=2e-6"],
                    [short]])
    with caplog.at_level("WARNING", logger="granchan.ensemble"):
        simulate_many(runs)
    assert [r.getMessage() for r in caplog.records] == [
        "simulate_many: 2 of 4 configs run one by one: no other config shares its packing "
        "and solver settings (a group of one)"]
    # a sweep's plan: 4 points of 16 that record contacts (the other 12 one batch)
    points = configs([[f"striker.velocity={1 + k / 8}"] + (["output.contacts=true"]
                      if k % 4 == 0 else []) for k in range(16)])
    batches, reasons = plan_noted(points)
    assert sorted(len(b) for b in batches) == [1] * 4 + [12]

    class Task:
        def __init__(self, config):
            self.config = lambda: config

    _, note = group_tasks_noted([Task(c) for c in points])
    assert note == ("4 of 16 points run one by one: output.contacts = true (the ensemble "
                    "kernel records no contact lists)")
    assert group_tasks_noted([Task(c) for c in points[1:4]])[1] == (
        "3 of 3 points run one by one: fewer than 8 points share their packing and solver "
        "settings (a batch is at least 8 wide)")


# --- stopped batches, checkpoints and resume ---------------------------------------------
@pytest.mark.parametrize("variant", [
    ["solver.threads=1"],
    ["solver.integrator=verlet"],
    ["contact.normal=thornton", "material.yield_pressure=1e9"],
], ids=["rk4", "verlet", "thornton"])
def test_a_stopped_batch_resumes_from_its_checkpoint_bit_for_bit(tmp_path, variant):
    """Stopped at chunk boundaries (twice: the second run continues from the first's
    checkpoint), saved, and continued by a fresh batch from the checkpoint: every member
    is its uninterrupted run (rebuilds and an unstable member included), and the finished
    batch's checkpoint is gone."""
    from granchan.errors import Interrupted
    from granchan.io.checkpoint import BatchCheckpoints

    runs = configs(VERLET, variant)
    whole = simulate_many(runs)
    store = BatchCheckpoints(tmp_path)
    for chunks in (3, 5):  # (Pace: 1, 4, 16, ... steps a chunk, then by wall time)
        calls = iter(range(10**6))
        with pytest.raises(Interrupted, match="every batch checkpointed"):
            simulate_many(runs, stop=lambda: next(calls) >= chunks, store=store)
        assert len(store.held()) == 1
    saved = store.load(runs)
    assert saved is not None and 21 < saved[1]["step"] < 2000
    shares = []
    resumed = simulate_many(runs, store=store, progress=lambda done, total: shares.append(done))
    assert not store.held()
    assert shares[0] > 0 and shares[-1] == len(runs)  # it started where it was saved
    for member, alone in zip(resumed, whole):
        assert_same_run(alone, member)


def test_a_checkpoint_of_other_members_is_not_taken(tmp_path):
    from granchan.errors import Interrupted
    from granchan.io.checkpoint import BatchCheckpoints

    runs, store = configs(), BatchCheckpoints(tmp_path)
    with pytest.raises(Interrupted):
        simulate_many(runs, stop=lambda: True, store=store)
    other = configs(extra=["striker.velocity=0.6"])
    assert store.load(runs) is not None and store.load(other) is None


# --- streamed members: rows handed to run files as the batch runs -----------------------
def _member_files(tmp_path, runs, tag=""):
    from granchan.io.member_file import MemberFile

    return [MemberFile(tmp_path / f"m{tag}{k}.h5", c) for k, c in enumerate(runs)]


def assert_same_file(path, alone):
    from granchan.io.runfile import read_run

    read = read_run(path)
    assert_same_run(alone, read)
    assert read.closure_error == alone.closure_error


@pytest.mark.parametrize("variant", [
    [], ["solver.integrator=verlet"], ["contact.normal=thornton", "material.yield_pressure=1e9"],
], ids=["rk4", "verlet", "thornton"])
def test_streamed_members_write_their_single_runs_files(tmp_path, monkeypatch, variant):
    """Chunk buffers of a few rows (many appends, each member's own end, an unstable
    member's rows stopping before its bad step): every member's file holds its single
    run's rows bit for bit."""
    from granchan import ensemble_batch

    from granchan.io.runfile import write_run

    monkeypatch.setattr(ensemble_batch, "BUFFER_BYTES", 40_000)
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    runs = configs(VERLET, variant)
    sinks = _member_files(tmp_path, runs)
    streamed = simulate_many(runs, sinks=sinks)
    alone = [simulate(c) for c in runs]
    assert [r.status for r in alone] == ["complete"] * 5 + ["unstable"]
    for k, (sink, member, single) in enumerate(zip(sinks, streamed, alone)):
        assert member.position.shape[0] == 0  # (the rows are in the file, not in memory)
        assert member.closure_error == single.closure_error
        path = sink.finish(member)
        assert_same_file(path, single)
        assert not any(p.exists() for p in sink.partials)
        # byte for byte the file of the run written whole, however its appends were split
        assert path.read_bytes() == write_run(tmp_path / f"whole{k}.h5", runs[k],
                                              single).read_bytes()


def test_a_stopped_streamed_batch_resumes_into_the_same_files(tmp_path, monkeypatch):
    """Stopped twice at chunk boundaries with row buffers smaller than a chunk's rows:
    the checkpoint holds no rows, only each file's counts; the rows written after it are
    dropped and written again on resume, and the files are the uninterrupted runs'."""
    from granchan import ensemble_batch
    from granchan.errors import Interrupted
    from granchan.io.checkpoint import BatchCheckpoints

    monkeypatch.setattr(ensemble_batch, "BUFFER_BYTES", 40_000)
    monkeypatch.setenv("SOURCE_DATE_EPOCH", "0")
    runs = configs(VERLET)
    store = BatchCheckpoints(tmp_path)
    for chunks in (3, 6):
        calls = iter(range(10**6))
        sinks = _member_files(tmp_path, runs)
        with pytest.raises(Interrupted, match="every batch checkpointed"):
            simulate_many(runs, stop=lambda: next(calls) >= chunks, store=store, sinks=sinks)
        for sink in sinks:
            sink.close()
    arrays, counters = store.load(runs)
    assert not any(key.startswith("outputs/") and key != "outputs/initial_energy"
                   for key in arrays)
    assert counters["samples"] > 0 and (arrays["lane_rows"][:, 0] > 0).all()
    with open(sinks[0].partials[0], "ab") as f:  # rows past the checkpoint's: dropped
        f.write(np.ones((3, sinks[0].widths[0])).tobytes())
    sinks = _member_files(tmp_path, runs)
    resumed = simulate_many(runs, store=store, sinks=sinks)
    assert not store.held()
    uninterrupted = _member_files(tmp_path, runs, "whole")
    whole = simulate_many(runs, sinks=uninterrupted)
    for sink, member, config, other, run in zip(sinks, resumed, runs, uninterrupted, whole):
        assert_same_file(sink.finish(member), simulate(config))
        assert sink.path.read_bytes() == other.finish(run).read_bytes()  # byte for byte
