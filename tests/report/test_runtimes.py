import pytest

from yodo.errors import ArtifactError
from yodo.report.runtimes import RuntimesConfig, jobs, per_rule, run_stage

HEAD = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def _bench(path, wall, cpu, rss=100.0):
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(HEAD + f"{wall}\t0:00:01\t{rss}\t1\t1\t1\t0\t0\t50\t{cpu}\n")


def test_per_rule_sums_the_jobs_benchmarks(tmp_path):
    _bench(tmp_path / "trials" / "paper" / "ours" / "a.tsv", 10.0, 8.0)
    _bench(tmp_path / "trials" / "paper" / "kpam" / "a.tsv", 30.0, 20.0, rss=300.0)
    _bench(tmp_path / "assets" / "gear.tsv", 4.0, 4.0)
    table = per_rule(jobs(tmp_path)).set_index("rule")
    assert table.loc["trials", "jobs"] == 2 and table.loc["trials", "wall_s_total"] == 40.0
    assert table.loc["trials", "wall_s_median"] == 20.0 and table.loc["trials", "max_rss_mb"] == 300.0
    assert table.loc["all jobs", "jobs"] == 3 and table.loc["all jobs", "cpu_s_total"] == 32.0
    assert list(table.index[:2]) == ["trials", "assets"]  # the costliest first
    run_stage(RuntimesConfig(benchmarks_dir=str(tmp_path), out_dir=str(tmp_path / "out")))
    assert "| trials | 2 |" in (tmp_path / "out" / "runtimes.md").read_text()


def test_a_corrupt_benchmark_file_is_named(tmp_path):
    (tmp_path / "assets").mkdir()
    (tmp_path / "assets" / "gear.tsv").write_text("garbage")
    with pytest.raises(ArtifactError, match="gear.tsv"):
        jobs(tmp_path)
