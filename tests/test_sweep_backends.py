"""The same sweep of the real world on the local pool and on a real Dask LocalCluster:
identical result tables (less ``wall_time_s``); a run that raises is recorded."""

import math
from pathlib import Path

import pytest

from sweep_fake import fake_run
from twin.sweep import DaskBackend, LocalPool, ResultStore, SlurmOptions, make_plan, run_seed, run_sweep, without
from twin.sweep.slurm import job_script, make_cluster

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = str(ROOT / "scenarios" / "default.yaml")
TINY = str(Path(__file__).parent / "data" / "sweep_tiny.yaml")
SETS = ["battery.capacity_wh=150,500", "robots[0].speed_mps=1.0,1.5", "mission.duration_s=2700"]
RUNS = 3


def canon(table):
    """Rows as plain values, NaN made comparable."""
    rows = without(table).to_pylist()
    return [{k: ("nan" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()} for r in rows]


def sweep(out, backend, chunk=None):
    plan = make_plan([DEFAULT], SETS, RUNS)
    outcome = run_sweep(plan, out, backend, progress=False, chunk=chunk)
    return outcome, ResultStore(out).read()


@pytest.fixture(scope="module")
def pool_result(tmp_path_factory):
    return sweep(tmp_path_factory.mktemp("pool"), LocalPool(2), chunk=2)


def test_local_pool_records_every_run(pool_result):
    outcome, table = pool_result
    assert table.num_rows == outcome.total == 4 * RUNS and outcome.failed == 0
    rows = table.to_pylist()
    assert [(r["point"], r["run"]) for r in rows] == [(p, r) for p in range(4) for r in range(RUNS)]
    assert all(r["seed"] == run_seed(20261213, r["run"]) == r["summary.seed"] for r in rows)
    assert all(r["summary.robots.boat1.energy_wh"] == r["metric.energy_wh"] for r in rows)
    assert isinstance(rows[0]["summary.tags.carp01.true_xy_m"], list)
    assert {r["metric.tags_total"] for r in rows} == {15}
    # the points differ: a bigger pack ends fuller
    soc = {(r["param.battery.capacity_wh"], r["run"]): r["metric.battery_left_soc"] for r in rows
           if r["param.robots[0].speed_mps"] == 1.0}
    assert all(soc[(500, k)] > soc[(150, k)] for k in range(RUNS))


def test_dask_local_cluster_gives_the_same_table(pool_result, tmp_path):
    _, pool_table = pool_result
    outcome, dask_table = sweep(tmp_path, DaskBackend(workers=2), chunk=3)
    assert outcome.ran == 4 * RUNS
    assert dask_table.column_names == pool_table.column_names
    assert canon(dask_table) == canon(pool_table)
    assert dask_table.column("summary.wall_time_s") != pool_table.column("summary.wall_time_s")


def _warm_modules_loaded() -> bool:
    import sys

    from twin.sweep.backends import WARM_MODULES

    return all(m in sys.modules for m in (*WARM_MODULES, "twin.world"))


def _malloc_trim_threshold():
    import os

    return os.environ.get("MALLOC_TRIM_THRESHOLD_")


def test_local_cluster_workers_import_the_run_before_any_task():
    with DaskBackend(workers=1) as backend:
        assert set(backend.client.run(_warm_modules_loaded).values()) == {True}
        # and they keep glibc's adaptive malloc (Dask's nanny would set a trim threshold)
        assert set(backend.client.run(_malloc_trim_threshold).values()) == {None}


def test_an_existing_scheduler_gives_the_same_table(pool_result, tmp_path):
    from distributed import LocalCluster

    _, pool_table = pool_result
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        _, table = sweep(tmp_path, DaskBackend(address=cluster.scheduler_address))
    assert canon(table) == canon(pool_table)


def test_one_worker_and_other_chunks_give_the_same_table(pool_result, tmp_path):
    _, pool_table = pool_result
    _, one = sweep(tmp_path, LocalPool(1), chunk=5)
    assert canon(one) == canon(pool_table)


def test_a_run_that_raises_is_recorded_with_its_message(tmp_path):
    plan = make_plan([TINY], ["battery.capacity_wh=13,300"], 4)
    outcome = run_sweep(plan, tmp_path, LocalPool(2), run_fn=fake_run, progress=False, chunk=3)
    rows = ResultStore(tmp_path).read().to_pylist()
    failed = [r for r in rows if r["status"] == "failed"]
    assert len(rows) == 8 and len(failed) == outcome.failed == 4  # every run at 13 Wh, none dropped
    assert {r["param.battery.capacity_wh"] for r in failed} == {13}
    assert all(r["error"] == "ValueError: battery of 13 Wh is unlucky" for r in failed)
    assert "fake_run" in failed[0]["traceback"]
    assert failed[0]["repro"].startswith("twin run ") and f"--seed {failed[0]['seed']}" in failed[0]["repro"]
    assert all(r["status"] == "ok" and r["error"] is None for r in rows if r not in failed)


def test_slurm_job_script_follows_the_options(tmp_path):
    cluster = make_cluster(SlurmOptions(queue="short", account="carp", cores=8, memory="16GB",
                                        walltime="02:30:00", jobs=3, host="127.0.0.1", extra=["--qos=low"],
                                        log_directory=str(tmp_path / "logs")))
    try:
        script = job_script(cluster)
    finally:
        cluster.close()
    lines = script.splitlines()
    assert "#SBATCH -p short" in lines
    assert "#SBATCH -A carp" in lines
    assert "#SBATCH -t 02:30:00" in lines
    assert "#SBATCH --qos=low" in lines
    assert "#SBATCH --cpus-per-task=8" in lines
    assert any(l.startswith("#SBATCH --mem=") for l in lines)
    assert "export OMP_NUM_THREADS=1" in lines
    worker = next(l for l in lines if "dask_worker" in l)
    assert "--nworkers 8" in worker and "--nthreads 1" in worker and "tcp://127.0.0.1:" in worker
    assert "--name twin-sweep-0" in worker  # the first job's name, as submitted
    assert f"#SBATCH -e {tmp_path}/logs/twin-sweep-%J.err" in lines


def test_a_cached_point_loads_as_a_full_load():
    from twin.scenario import load_scenario
    from twin.sweep.runner import load_point

    text = Path(DEFAULT).read_text()
    over = [["battery.capacity_wh", 300], ["robots[0].speed_mps", 1.5]]
    for seed in (1, 2, 2**62):
        got = load_point(text, DEFAULT, over, seed)
        assert got == load_scenario(DEFAULT, over, seed=seed) and got.seed == seed
        assert got.mission.settings == load_scenario(DEFAULT, over, seed=seed).mission.settings
    assert load_point(text, DEFAULT, over, 1) is not load_point(text, DEFAULT, over, 1)  # a copy per run
