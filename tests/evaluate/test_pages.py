"""python -m evaluate.pages: the results page and the README's headline come from a run."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import pytest

from evaluate import pages

ROOT = Path(__file__).resolve().parents[2]


def cell(success: float, rms: float, episodes: int = 100, settle: float | None = 0.0) -> dict:
    return {
        "episodes": float(episodes),
        "success_rate": success,
        "success_ci_low": max(success - 0.05, 0.0),
        "success_ci_high": min(success + 0.05, 1.0),
        "rms_error_deg_mean": rms,
        "rms_error_deg_ci_low": rms * 0.9,
        "rms_error_deg_ci_high": rms * 1.1,
        "settling_time_s_mean": settle,
    }


def test_the_committed_pages_are_what_the_committed_summary_gives():
    # the results page and the README's headline table are never typed by hand
    assert (
        pages.main(["--check", "--docs", str(ROOT / "docs"), "--readme", str(ROOT / "README.md")])
        == 0
    )


def test_a_family_pools_its_episodes():
    # robust-flip: 990 of 1000 at 2°, robust-planned-flip: 100 of 100 at 4° → 1090/1100, 2.18°
    summary = {
        "robust-flip": {"a": cell(0.99, 2.0, 1000)},
        "robust-planned-flip": {"a": cell(1.0, 4.0, 100)},
        "my-new-scenario": {"a": cell(0.5, 1.0)},
    }
    success, rms, n = pages.pooled(
        [summary["robust-flip"]["a"], summary["robust-planned-flip"]["a"]]
    )
    assert n == 1100
    assert success == pytest.approx(1090 / 1100)
    assert rms == pytest.approx((2.0 * 1000 + 4.0 * 100) / 1100)
    table = pages.headline(summary, "results.md")
    assert "| randomised vehicles, ±20 % (2) | 1,100 | 99% · 2.2° |" in table
    assert "| other scenarios (1) | 100 | 50% · 1° |" in table  # an unknown scenario is kept


def test_nulls_read_back_as_evaluate_meant_them():
    decoded = pages.decode(
        {"s": {"c": {"settling_time_s_mean": None, "flip_duration_s_mean": None}}}
    )
    assert decoded["s"]["c"]["settling_time_s_mean"] == math.inf  # never settled
    assert math.isnan(decoded["s"]["c"]["flip_duration_s_mean"])  # does not apply
    # a run that lists its unbounded metrics: a limit search that completed no duration
    cell = {
        "flip_duration_s_mean": None,
        "rms_error_deg_mean": None,
        "unbounded": ["flip_duration_s_mean"],
    }
    marked = pages.decode({"s": {"c": cell}})["s"]["c"]
    assert marked["flip_duration_s_mean"] == math.inf and math.isnan(marked["rms_error_deg_mean"])
    assert "unbounded" not in marked


def run_folder(tmp_path: Path, complete: bool = True) -> Path:
    run = tmp_path / "run"
    run.mkdir()
    summary = {"paper-flip": {"a": cell(1.0, 0.1), "b": cell(0.9, 0.3, settle=None)}}
    config = {
        "command": "python -m evaluate --output run",
        "plant": "full",
        "complete": complete,
        "controllers": ["a", "b"],
    }
    (run / "metrics.json").write_text(
        json.dumps({"config": config, "summary": summary, "episodes": []})
    )
    (run / "comparison.png").write_bytes(b"png")
    return run


def docs_tree(tmp_path: Path) -> tuple[Path, Path]:
    docs = tmp_path / "docs"
    (docs / "results").mkdir(parents=True)
    (docs / "results" / "mine.txt").write_text("not the tool's")
    readme = tmp_path / "README.md"
    readme.write_text(f"# x\n\n{pages.BEGIN}\nold\n{pages.END}\n\nrest\n")
    return docs, readme


def test_a_run_writes_the_page_the_headline_and_keeps_other_files(tmp_path):
    run = run_folder(tmp_path)
    docs, readme = docs_tree(tmp_path)
    args = ["--docs", str(docs), "--readme", str(readme)]
    assert pages.main([str(run), *args]) == 0
    page = (docs / "results.md").read_text()
    assert "| paper-flip | b | 90% [85%–95%] |" in page and "inf" in page  # b never settled
    assert "![comparison](results/comparison.png)" in page
    text = readme.read_text()
    assert text.startswith("# x\n\n") and text.endswith("\n\nrest\n") and "old" not in text
    assert "| paper tests 1 and 2 (1) | 100 | 100% · 0.1° | 90% · 0.3° |" in text
    assert (docs / "results" / "mine.txt").read_text() == "not the tool's"
    assert pages.main(["--check", *args]) == 0
    (docs / "results.md").write_text(page.replace("90%", "95%"))  # edited by hand
    assert pages.main(["--check", *args]) == 1


def test_bad_input_is_refused_with_one_clear_error(tmp_path, capsys):
    docs, readme = docs_tree(tmp_path)
    args = ["--docs", str(docs), "--readme", str(readme)]
    assert pages.main([str(tmp_path / "nowhere"), *args]) == 2
    assert "run `python -m evaluate --output" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # an interrupted run is no result
        pages.main([str(run_folder(tmp_path, complete=False)), *args])
    assert "interrupted" in capsys.readouterr().err
    shutil.rmtree(tmp_path / "run")
    readme.write_text("# no markers\n")
    assert pages.main([str(run_folder(tmp_path)), *args]) == 2
    assert "add the markers" in capsys.readouterr().err
