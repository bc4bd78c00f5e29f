"""Which online prior the sweep's adaptive H2 runs with, and what its report says about it."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from rotor_core.layout import RotorLayout
from rotor_core.resources import package_file

from ltp_ident.online_prior import OnlinePrior
from rotor_pipeline.sweep import SweepPlan, _prior_sentence, build_online_prior, campaign_ensembles

LAYOUT = RotorLayout(4, 24, 3)


def online_yaml(tmp_path, **top) -> str:
    config = yaml.safe_load(open(package_file("ltp_ident", "config/online_hub_h2.yaml")))
    config.update(top)
    path = tmp_path / "online.yaml"
    path.write_text(yaml.safe_dump(config))
    return str(path)


def test_a_prior_the_online_yaml_names_is_recorded_and_nothing_is_built(tmp_path):
    n = 5
    named = OnlinePrior(np.zeros(3), np.ones(3), np.eye(n), np.zeros((n, 3)), 42, {}).save(tmp_path / "mine.npz")
    built = tmp_path / "sweep" / "online_prior.npz"
    record = build_online_prior(
        SweepPlan(), online_yaml(tmp_path, prior=str(named)), [(0.28, tmp_path / "no_ensemble")], built, LAYOUT
    )
    assert record == {"file": str(named), "source": "online YAML", "revolutions": 42, "weight_revolutions": 10.0}
    assert not built.exists()  # ident_node takes the YAML's file: the campaign's ensemble is not read
    assert "mine.npz: 42 revolutions, weighted as 10 of them" in _prior_sentence(record)


def test_the_campaign_prior_needs_its_ensemble_and_a_weight(tmp_path):
    built = tmp_path / "online_prior.npz"
    with pytest.raises(FileNotFoundError, match="identification ensemble"):
        build_online_prior(SweepPlan(), online_yaml(tmp_path), [(0.28, tmp_path / "no_ensemble")], built, LAYOUT)
    unweighted = online_yaml(tmp_path, online={"prior_revolutions": 0})
    assert build_online_prior(SweepPlan(), unweighted, [(0.28, tmp_path / "no_ensemble")], built, LAYOUT) is None


def test_the_campaign_ensembles_follow_its_gain_schedule(tmp_path):
    schedule = tmp_path / "controllers" / "d_schedule.yaml"
    schedule.parent.mkdir()
    entries = [{"advance_ratio": 0.28, "file": "d.npz"}, {"advance_ratio": 0.17, "file": "d_mu0.170.npz"}]
    schedule.write_text(yaml.safe_dump({"variable": "advance_ratio", "controllers": entries}))
    found = campaign_ensembles(tmp_path, {"d": tmp_path / "controllers" / "d.npz", "d_scheduled": schedule}, "d")
    assert found == [(0.28, tmp_path / "bags" / "ident"), (0.17, tmp_path / "bags" / "ident_mu0.170")]
    (tmp_path / "bags" / "ident").mkdir(parents=True)
    (tmp_path / "bags" / "ident" / "manifest.yaml").write_text("runs: []\n")
    with pytest.raises(FileNotFoundError, match="ident_mu0.170"):  # every point's ensemble is needed
        build_online_prior(SweepPlan(), online_yaml(tmp_path), found, tmp_path / "p.npz", LAYOUT)
