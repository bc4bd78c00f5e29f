"""Which online prior the sweep's adaptive H2 runs with, and what its report says about it."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from rotor_core.layout import RotorLayout
from rotor_core.resources import package_file

from ltp_ident.online_prior import OnlinePrior
from rotor_pipeline.sweep import SweepPlan, _prior_sentence, build_online_prior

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
        SweepPlan(), online_yaml(tmp_path, prior=str(named)), tmp_path / "no_ensemble", built, LAYOUT
    )
    assert record == {"file": str(named), "source": "online YAML", "revolutions": 42, "weight_revolutions": 3.0}
    assert not built.exists()  # ident_node takes the YAML's file: the campaign's ensemble is not read
    assert "mine.npz: 42 revolutions, weighted as 3 of them" in _prior_sentence(record)


def test_the_campaign_prior_needs_its_ensemble_and_a_weight(tmp_path):
    built = tmp_path / "online_prior.npz"
    with pytest.raises(FileNotFoundError, match="identification ensemble"):
        build_online_prior(SweepPlan(), online_yaml(tmp_path), tmp_path / "no_ensemble", built, LAYOUT)
    unweighted = online_yaml(tmp_path, online={"prior_revolutions": 0})
    assert build_online_prior(SweepPlan(), unweighted, tmp_path / "no_ensemble", built, LAYOUT) is None
