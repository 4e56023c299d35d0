"""The benchmark suite's bookkeeping: the machine's load next to every figure, and
README's table written from the output file (never typed by hand)."""

import sys
import time

from conftest import ROOT

sys.path.insert(0, str(ROOT))

from benchmarks import load, readme, suite  # noqa: E402


def test_load_meter_counts_other_processes_not_ours():
    with load.LoadMeter() as meter:
        t = time.perf_counter()
        while time.perf_counter() - t < 0.3:   # busy here: our own time, not the others'
            pass
    assert meter.load.seconds >= 0.3
    if meter.load.others_cores is not None:
        assert 0 <= meter.load.others_cores < 2.5
    assert load.Load(0.5, 1.0).busy(0.15) and not load.Load(0.1, 1.0).busy(0.15)
    assert not load.Load(None, 1.0).busy(0.15)


def test_timed_keeps_the_minimum_and_records_load(monkeypatch):
    monkeypatch.setattr(suite, "WAIT_S", 0.0)
    monkeypatch.setattr(suite, "RETRIES", 0)
    calls = []
    t = suite.timed({"a": lambda: calls.append(1), "b": lambda: time.sleep(0.002)}, 3)
    assert len(calls) == 4                                  # a warm-up and three rounds
    assert t.best["b"] >= 0.002 and t.best["b"] <= t.median["b"]
    fields = suite.load_fields(t.load, threads=t.threads)
    assert set(fields) == {"threads", "cores", "others_cores", "busy"}


def test_a_figure_taken_on_a_busy_machine_is_taken_again(monkeypatch):
    readings = iter([0.9, 0.05])      # others held 0.9 of a core the first time, then 0.05

    class Meter:
        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.load = load.Load(next(readings), 1.0)

    monkeypatch.setattr(suite, "LoadMeter", Meter)
    monkeypatch.setattr(suite, "WAIT_S", 0.0)
    monkeypatch.setattr(suite, "RETRIES", 2)
    takes = []
    result, seen = suite.measured(lambda: takes.append(len(takes)) or len(takes))
    assert takes == [0, 1] and result == 2 and seen.others_cores == 0.05
    assert not suite.load_fields(seen)["busy"]


def results(busy: bool) -> dict:
    office = {"case": "office 1024x1024", "sites": 64, "gridcov_dijkstra_s": 0.0125, "scipy_solve_s": 0.32,
              "dijkstra_vs_scipy_solve": 25.6, "dijkstra_ns_per_free_cell": 12.7, "moments_pass_s": 0.0037,
              "dijkstra_vs_moments_pass": 3.38, "skimage_mcp_s": 0.5, "dijkstra_vs_skimage": 40.0,
              "gridcov_fmm_s": 0.028, "skfmm_distance_s": 0.3, "fmm_vs_skfmm_distance": 10.7,
              "skfmm_distance_labels_s": 0.65, "fmm_vs_skfmm_labels": 23.2,
              "threads": 2, "cores": 2, "others_cores": 0.31 if busy else 0.02, "busy": busy}
    return {"machine": "test machine", "sections": {"partitions": [office]}}


def test_readme_table_comes_from_the_results_and_marks_a_busy_machine(tmp_path):
    page = tmp_path / "README.md"
    page.write_text("# x\n\n<!-- benchmarks:table -->\nold table\n<!-- /benchmarks:table -->\n\nafter\n")
    missing = readme.update(page, results(busy=False))
    text = page.read_text()
    assert "old table" not in text and text.endswith("after\n")
    assert "| Dijkstra partition, office 1024 x 1024, 64 sites | 12.5 ms | scipy csgraph solve alone 320 ms | " \
           "**25.6x** |" in text
    assert "3.38x the pass" in text and "12.7 ns per free cell" in text
    assert "at most 0.02 cores" in text and "busy machine" not in text
    assert any("warehouse" in m for m in missing)        # not in these results: left out, said so
    readme.update(page, results(busy=True))
    assert "(busy machine)" in page.read_text()
