"""Building studies end to end: the folder (page, clips, key), study 1 with ego video, the sources
backed by trained stage-2 runs (and study 1's stand-ins), the CLI commands, and the loopback server."""

from __future__ import annotations

import json
import urllib.error
import urllib.request
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from egoego_lib.models import SamplerConfig
from egoego_lib.study.build import KEY_FILE, RATER_DIR, StudyConfig, build_study
from egoego_lib.study.command import study_analyze_command, study_build_command, study_simulate_command
from egoego_lib.study.design import ATTENTION_SOURCE, CSV_COLUMNS, GROUND_TRUTH, Example, StudyError, StudyKey
from egoego_lib.study.render import RenderStyle, write_video
from egoego_lib.study.server import StudyServer, loopback_host
from egoego_lib.study.sources import heldout_examples, study1_sources, study2_sources
from egoego_lib.train import default_config, train, with_overrides
from tests.unit.test_study_design import toy_examples, toy_sources
from tests.unit.test_train import small_data

SMALL = RenderStyle(width=96, height=72, fps=10, supersample=1)


def small_config(study: int = 2, attention: int = 1) -> StudyConfig:
    return StudyConfig(study=study, attention_checks=attention, min_watch_seconds=0.0, style=SMALL)  # type: ignore[arg-type]


def ego_examples(tmp_path: Path, count: int = 2, frames: int = 20) -> list[Example]:
    """Study-1 examples: toy ground truth with a synthetic ego video (a moving gradient)."""
    out = []
    for ex in toy_examples(count, frames):
        video = tmp_path / f"{ex.example_id}-ego.mp4"
        grad = np.linspace(0, 255, 64, dtype=np.uint8)[None, :, None]
        write_video(
            (np.broadcast_to(np.roll(grad, 3 * t, axis=1), (48, 64, 3)) for t in range(frames + 5)), video, 30
        )
        out.append(Example(ex.example_id, ex.clip, ex.origin, video=video, frames=(0, frames)))
    return out


def test_build_writes_a_blind_page_clips_and_a_complete_key(tmp_path):
    out = tmp_path / "study"
    built = build_study(out, toy_examples(2, 20), toy_sources(), small_config(attention=1), progress=False)
    key = StudyKey.load(out / KEY_FILE)
    assert key.questions == built.key.questions
    assert (
        sum(not q.attention for q in key.questions) == 2 * 6 and sum(q.attention for q in key.questions) == 1
    )
    rater = out / RATER_DIR
    assert (rater / "index.html").is_file() and not (rater / KEY_FILE).exists()
    clips = {p.name for p in (rater / "clips").glob("*.mp4")}
    assert len(clips) == 2 * 4 + 1  # every (example, source) once, plus the corrupted copy
    for q in key.questions:
        assert (rater / q.clip_left).is_file() and (rater / q.clip_right).is_file()
        assert q.clip_left != q.clip_right
    names = [*key.source_names, ATTENTION_SOURCE]
    assert not any(n in c for n in names for c in clips), "clip file names must not reveal the source"
    metrics = key.examples[0]["metrics"]
    assert (
        metrics[GROUND_TRUTH]["MPJPE"] == 0.0 < metrics["egoego"]["MPJPE"] < metrics["avatarposer"]["MPJPE"]
    )
    assert metrics["avatarposer"]["Accel"] > 2 * metrics[GROUND_TRUTH]["Accel"]  # 3 cm of jitter
    assert "egoego study analyze" in (out / "README.md").read_text()
    # The same inputs give the same study; a rebuild after responses were collected is refused.
    again = build_study(out, toy_examples(2, 20), toy_sources(), small_config(attention=1), progress=False)
    assert again.key.study_id == key.study_id and again.key.questions == key.questions
    (out / "responses" / "r1.csv").write_text(",".join(CSV_COLUMNS) + "\n")
    with pytest.raises(StudyError, match="responses were already collected"):
        build_study(out, toy_examples(2, 20), toy_sources(), small_config(), progress=False)


def test_study_one_shows_the_ego_video_cut_to_the_example(tmp_path):
    built = build_study(
        tmp_path / "s1", ego_examples(tmp_path, 2, 20), toy_sources(), small_config(1), progress=False
    )
    key = built.key
    assert key.study == 1 and "first-person video" in key.prompt
    videos = {q.example_id: q.video for q in key.questions}
    assert all(v and (tmp_path / "s1" / RATER_DIR / v).is_file() for v in videos.values())
    assert len(set(videos.values())) == 2
    with pytest.raises(StudyError, match="ego video"):
        build_study(tmp_path / "s1b", toy_examples(2, 20), toy_sources(), small_config(1), progress=False)


def test_study_one_lists_the_missing_video_methods():
    with pytest.raises(StudyError) as err:
        study1_sources({"egoego": lambda ex: ex.clip})
    for name in ("posereg", "kinpoly_of", "stand_ins=True"):
        assert name in str(err.value)
    assert "egoego (" not in str(err.value)


def test_heldout_examples_are_windows_of_the_test_split():
    examples = heldout_examples("data_tiny", "test", count=10, seconds=2.0, min_seconds=1.0)
    assert 1 <= len(examples) <= 10
    assert all(30 <= ex.num_frames <= 60 for ex in examples)
    assert len({ex.origin for ex in examples}) == len(examples)
    assert len(heldout_examples("data_tiny", "test", count=2, seconds=2.0)) == 2


@pytest.fixture(scope="module")
def micro_runs(tmp_path_factory):
    """The three stage-2 models of the tiny profile, trained for 3 steps (seconds)."""
    root = tmp_path_factory.mktemp("study_runs")
    data = small_data(root / "data")
    runs = {}
    for kind in ("diffusion", "avatarposer", "kinpoly_head"):
        cfg = default_config(kind, "tiny")
        cfg = with_overrides(cfg, data=replace(cfg.data, sources=(str(data),)), steps=3, batch_size=4)
        runs[kind] = train(cfg, root / kind, progress=False).run_dir
    return runs


def test_stage2_sources_and_study_one_stand_ins_build(micro_runs, tmp_path):
    fast = SamplerConfig("ddim", 5)
    s2 = study2_sources("tiny", micro_runs, sampler=fast)
    assert [s.name for s in s2] == ["egoego", "avatarposer", "kinpoly_head", GROUND_TRUTH]
    ex = toy_examples(1, 20)[0]
    a, b = s2[0].motion(ex), s2[0].motion(ex)
    assert a.num_frames == 20 and np.array_equal(a.joints, b.joints)  # seeded per example
    assert np.allclose(a.joints[:, 15], ex.clip.joints[:, 15], atol=1.5)  # follows the given head, roughly
    s1 = study1_sources(stand_ins=True, run_dirs=micro_runs, sampler=fast)
    assert [s.name for s in s1] == ["egoego", "posereg", "kinpoly_of", GROUND_TRUTH]
    assert all(s.stand_in and "stand-in" in s.stand_in for s in s1[:3]) and s1[3].stand_in is None
    built = build_study(tmp_path / "s1", ego_examples(tmp_path, 1, 20), s1, small_config(1), progress=False)
    assert set(built.key.stand_ins) == {"egoego", "posereg", "kinpoly_of"}
    assert "Stand-ins" in (tmp_path / "s1" / "README.md").read_text()
    with pytest.raises(StudyError, match="full profile does not train"):
        study2_sources("full")


def test_cli_build_simulate_analyze(micro_runs, tmp_path, capsys):
    out = tmp_path / "cli"
    runs = [f"{k}={v}" for k, v in micro_runs.items()]
    rc = study_build_command(
        out, study=2, examples=1, seconds=1.0, attention_checks=1, runs=runs, min_watch_seconds=0
    )
    assert rc == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["questions"] == 6 and summary["attention_checks"] == 1
    # study 1 checks its run folders before loading (or training) anything
    missing = f"posereg={tmp_path / 'no_such_run'}"
    assert study_build_command(tmp_path / "s1", study=1, runs=[*runs, missing]) == 2
    assert "no_such_run" in capsys.readouterr().err
    sim = tmp_path / "sim.csv"
    assert study_simulate_command(out, sim, raters=8) == 0
    capsys.readouterr()
    q = StudyKey.load(out / KEY_FILE).questions[0]
    with sim.open("a") as f:
        f.write(f"sim-01,2,{q.question_id},{q.example_id},{q.source_left},{q.source_right},up\n")
    result_path = tmp_path / "a.json"
    rc = study_analyze_command(
        [sim],
        result_path,
        key=out / KEY_FILE,
        markdown=tmp_path / "a.md",
        chart=tmp_path / "a.png",
        bootstrap=50,
    )
    printed = capsys.readouterr()
    assert rc == 0 and "SIMULATED" in printed.out and f"{sim}:58: malformed" in printed.err
    result = json.loads(result_path.read_text())
    assert result["counts"]["rows_read"] == 8 * 7 + 1 and result["counts"]["rows_rejected"] == 1
    assert (tmp_path / "a.png").stat().st_size > 1000 and "Bradley" in (tmp_path / "a.md").read_text()
    assert study_analyze_command([sim], result_path, key=out / KEY_FILE, bootstrap=0, strict=True) == 1
    assert study_analyze_command([tmp_path / "none.csv"], result_path, key=out / KEY_FILE) == 2


def _request(url: str, data: bytes | None = None, headers: dict | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(
        url, data=data, headers=headers or {}, method="POST" if data is not None else "GET"
    )
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def test_loopback_server_serves_the_page_and_saves_answers(tmp_path):
    out = tmp_path / "served"
    built = build_study(out, toy_examples(1, 20), toy_sources(), small_config(attention=0), progress=False)
    q = built.key.questions[0]
    with pytest.raises(StudyError, match="loopback"):
        loopback_host("0.0.0.0")
    with pytest.raises(StudyError, match="loopback"):
        StudyServer(out, host="192.168.1.10")
    with StudyServer(out) as server:
        assert server.server_address[0] == "127.0.0.1"
        base = server.origin
        status, body = _request(f"{base}/api/status")
        assert status == 200 and json.loads(body)["study_id"] == built.key.study_id
        assert _request(server.url)[0] == 200
        assert _request(f"{base}/{q.clip_left}")[0] == 200
        assert _request(f"{base}/{KEY_FILE}")[0] == 404 and _request(f"{base}/../{KEY_FILE}")[0] == 404
        csv_text = (
            ",".join(CSV_COLUMNS)
            + f"\nr7,2,{q.question_id},{q.example_id},{q.source_left},{q.source_right},left\n"
        )
        status, _ = _request(f"{base}/api/responses", csv_text.encode(), {"Origin": "http://evil.example"})
        assert status == 403
        assert _request(f"{base}/api/responses", b"not,a,csv\n1,2,3\n")[0] == 400
        status, body = _request(f"{base}/api/responses", csv_text.encode(), {"Origin": base})
        assert status == 200 and json.loads(body)["rows"] == 1
    saved = list((out / "responses").glob("r7-*.csv"))
    assert len(saved) == 1 and saved[0].read_text() == csv_text
