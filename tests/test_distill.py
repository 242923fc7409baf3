"""Distilled students: training (quick, resumable), safe loading, accuracy against the committee mean, use in the GA only."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest
import torch

from wecviz.cli import main as cli_main
from wecviz.hydro.surrogate import (
    DEFAULT_MODEL_DIR,
    FAMILIES,
    PAIR_FAMILIES,
    SurrogateLoadError,
    load_models,
    load_student,
    save_models,
)
from wecviz.learn.distill import QUICK, _box, distill_family, teacher_inputs

STUDENT_TOLERANCE = 0.5
"""The shipped student's RMS error against the committee mean, as a fraction of one member's (same inputs)."""


@pytest.fixture(scope="module")
def models():
    return load_models()


@pytest.fixture(scope="module")
def student():
    s = load_student()
    assert s is not None, "no distilled students shipped in data/models (run `wecviz distill`)"
    return s


def _copy_models(tmp_path):
    out = tmp_path / "models"
    shutil.copytree(DEFAULT_MODEL_DIR, out)
    return out


def test_teacher_inputs_cover_the_box_and_the_ga_layouts(models):
    box = _box(models.committees["pair_exc"])
    x = teacher_inputs("pair_exc", 4000, np.random.default_rng(0), box, ga_fraction=0.5, box_fraction=0.1)
    lo, hi = box
    assert x.shape == (4000, 4)
    assert np.all(x >= lo - 1e-9) and np.all(x <= hi + 1e-9)
    # the whole box is reached (AR-infeasible corners included), and gaps cluster where 5-WEC layouts put them
    assert np.all(x.min(0) < lo + 0.05 * (hi - lo)) and np.all(x.max(0) > hi - 0.05 * (hi - lo))
    gap = np.exp(x[:, 2])
    assert 0.3 < np.mean((gap > 40) & (gap < 250)) < 0.95


def test_distill_family_resumes_from_its_checkpoint_as_if_uninterrupted(models, tmp_path):
    teacher = models.committees["pair_cross"]
    whole, done, _ = distill_family(teacher, "pair_cross", QUICK)
    assert done == QUICK.steps
    part, done, first = distill_family(teacher, "pair_cross", QUICK, work=tmp_path, budget_s=0.0)
    assert 0 < done < QUICK.steps  # stopped after the first pool's checkpoint
    resumed, done, total = distill_family(teacher, "pair_cross", QUICK, work=tmp_path)
    assert done == QUICK.steps and total > first > 0  # training time adds up over the runs
    for a, b in zip(resumed.weights + resumed.biases, whole.weights + whole.biases):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    assert not torch.equal(part.weights[-1], whole.weights[-1])
    # the student keeps its teacher's input box and output standardisation, as one member
    assert resumed.members == 1 and torch.equal(resumed.y_scale, teacher.y_scale) and torch.equal(resumed.x_hi, teacher.x_hi)


def test_quick_command_writes_students_that_load_next_to_a_copy(tmp_path, capsys):
    assert cli_main(["distill", "--quick", "--work", str(tmp_path / "work"), "--json"]) == 0
    entry = json.loads(capsys.readouterr().out)
    out = tmp_path / "work"
    assert (out / "distill.log").exists()
    models_dir = entry["out"].rsplit("/", 1)[0]
    s = load_student(models_dir)
    # students for the pair families, the committees themselves for the one-body families
    assert {f: c.members for f, c in s.committees.items()} == {f: 1 if f in PAIR_FAMILIES else 5 for f in FAMILIES}
    assert entry["teacher_sha256"] == json.loads((DEFAULT_MODEL_DIR / "manifest.json").read_text())["sha256"]
    assert set(entry["errors"]) == set(PAIR_FAMILIES) == set(entry["families"])
    assert cli_main(["distill", "--quick", "--steps", "0"]) == 2
    assert cli_main(["distill", "--quick", "--budget-minutes", "-1"]) == 2


def test_shipped_student_matches_the_committee_mean(models, student):
    """On uniform inputs over the box and on GA-like ones: closer to the mean than a member, by a stated margin."""
    for family in FAMILIES:
        teacher, net = models.committees[family], student.committees[family]
        if family not in PAIR_FAMILIES:
            assert net.members == teacher.members and torch.equal(net.weights[-1], teacher.weights[-1])  # the committee
            continue
        assert net.members == 1
        for ga in (0.0, 0.9):
            x = torch.as_tensor(teacher_inputs(family, 4096, np.random.default_rng(5), _box(teacher), ga, 0.1),
                                dtype=torch.float32)
            with torch.no_grad():
                y = teacher(x)
                mean, pred = y.mean(0), net(x)[0]
            scale = teacher.y_scale
            err = float((((pred - mean) / scale) ** 2).mean().sqrt())
            member = float((((y[0] - mean) / scale) ** 2).mean().sqrt())
            assert err < STUDENT_TOLERANCE * member, (family, ga, err, member)


def test_student_loading_is_checked(tmp_path):
    out = _copy_models(tmp_path)
    assert load_student(out) is not None
    weights = out / "student.safetensors"
    data = bytearray(weights.read_bytes())
    data[-5] ^= 0xFF
    weights.write_bytes(bytes(data))
    with pytest.raises(SurrogateLoadError, match="SHA-256"):
        load_student(out)
    shutil.copy(DEFAULT_MODEL_DIR / "student.safetensors", weights)
    manifest = json.loads((out / "manifest.json").read_text())
    manifest["student"]["teacher_sha256"] = "0" * 64
    (out / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(SurrogateLoadError, match="other committees"):
        load_student(out)


def test_retraining_the_committees_drops_their_student(models, tmp_path):
    out = _copy_models(tmp_path)
    save_models(load_models(out), out)
    assert "student" not in json.loads((out / "manifest.json").read_text())
    assert load_student(out) is None


def test_the_ga_fast_path_uses_the_student_and_reported_paths_the_committee(student):
    from wecviz.dashboard import backend
    from wecviz.hydro.providers import get_fast_provider, get_provider
    from wecviz.optimize.studies import make_evaluator

    make_evaluator.cache_clear()
    ga = make_evaluator("N46229")
    assert ga.provider is get_fast_provider() and ga.provider.terms.models.committees["pair_exc"].members == 1
    assert ga.omega.size < 200 and not ga.provider.spread
    committee = get_provider("sm-mbe").terms.models
    assert committee.members == 5
    for reported in (make_evaluator("N46229", spread=True), make_evaluator("N46229", n_omega=100),
                     backend.evaluator("N46229", "hist", "sm-mbe"), backend.evaluator("N46229", "hist", "sm-mbe", False)):
        assert reported.provider.terms.models is committee


def test_student_error_against_ms_mbe_stays_the_committees(student):
    """The shipped validation designs (2000, ms-mbe p_v recorded): the committee reproduces the summary, the student matches it."""
    from wecviz.hydro.surrogate import SurrogateTerms, load_default_terms
    from wecviz.learn.validation import SUMMARY_DIR, shipped_validation_errors

    summary = json.loads((SUMMARY_DIR / "summary.json").read_text())["errors"]["sm-mbe_vs_ms-mbe"]
    committee = shipped_validation_errors(load_default_terms())["vs_ms-mbe"]
    assert committee["n"] == summary["n"] and committee["p99"] == pytest.approx(summary["p99"], rel=1e-3)
    distilled = shipped_validation_errors(SurrogateTerms(student))["vs_ms-mbe"]
    assert distilled["p99"] <= 1.1 * committee["p99"] and distilled["max"] <= 1.1 * committee["max"]


def test_distill_names_a_bad_models_folder(tmp_path, capsys):
    assert cli_main(["distill", "--quick", "--models", str(tmp_path)]) == 2
    assert "--models" in capsys.readouterr().err
