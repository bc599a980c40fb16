"""Every MPC setting is reachable from a scenario's [mpc] table and recorded in summary.json."""

from __future__ import annotations

import re
from dataclasses import fields

import pytest

from noe.control.mpc import MPCConfig
from noe.errors import ConfigError
from noe.mission import mpc_config_from
from noe.scenario import MPCSection, scenario_from_dict

DERIVED = {"dt": "[sim] control_rate_hz", "update_steps": "[mpc] update_period_s",
           "basis": "[mpc] basis/n_basis/laguerre_pole", "q_weights": "[mpc] q_weights or tfta",
           "command_delay_steps": "[mpc] command_delay_s"}
"""MPCConfig fields that [mpc] sets in TOML terms rather than under their own name."""


def test_every_mpc_config_field_is_a_scenario_key_or_derived_from_one():
    keys = {f.name for f in fields(MPCSection)}
    for f in fields(MPCConfig):
        assert f.name in keys or f.name in DERIVED, f"MPCConfig.{f.name} cannot be set from a scenario"


def test_every_group_lists_every_field_once():
    grouped = [name for names in MPCConfig.GROUPS.values() for name in names]
    assert sorted(grouped) == sorted(f.name for f in fields(MPCConfig))


def test_non_default_settings_reach_the_controller_and_the_record():
    doc = {"sim": {"control_rate_hz": 40.0},
           "mpc": {"horizon_s": 8.0, "update_period_s": 0.25, "basis": "tent", "n_basis": 7, "solver": "osqp",
                   "cost_form": "absolute", "floor_form": "reference", "floor_margin_m": 1.5, "tfta": 3.0,
                   "r_weights": [0.2, 0.02, 0.03, 0.4], "state_constraints": "soft", "slack_weight": 1e5,
                   "inner_loop": "off", "nominal": "stabilised", "disturbance": "off", "trust_region": 0.05,
                   "prediction": "reference", "thrust_rate_limit": 19.6,
                   "prune": False,
                   "shift_warm_start": False, "simple_bounds": False}}
    cfg = mpc_config_from(scenario_from_dict(doc))
    assert (cfg.dt, cfg.update_steps, cfg.n_steps) == (0.025, 10, 321)
    assert cfg.q_weights == (1.0, 1.0, 3.0, 10.0) and cfg.basis.family == "tent" and cfg.basis.n_basis == 7
    record = cfg.to_dict()
    flat = {k: v for group in record.values() for k, v in group.items()}
    for key, value in doc["mpc"].items():
        if key in flat and key != "basis":
            assert flat[key] == value, key
    assert flat["basis"]["label"] == "tent:7" and flat["dt"] == 0.025


def test_command_delay_is_whole_control_periods():
    """[mpc] command_delay_s → MPCConfig.command_delay_steps at the control rate (0 by default: no compensation);
    a delay that is not a whole number of periods is refused with the nearest one named."""
    assert mpc_config_from(scenario_from_dict({})).command_delay_steps == 0
    cfg = mpc_config_from(scenario_from_dict({"sim": {"control_rate_hz": 40.0}, "mpc": {"command_delay_s": 0.05}}))
    assert cfg.command_delay_steps == 2
    with pytest.raises(ConfigError, match=r"whole number of control periods .* e\.g\. 0\.05"):
        mpc_config_from(scenario_from_dict({"mpc": {"command_delay_s": 0.06}}))


@pytest.mark.parametrize("key, value, fragment", [
    ("prune", 1, "true or false"),
    ("nominal", "banana", "'shifted', 'stabilised'"),
    ("trust_region", 2.0, "out of range [0, 1]"),
    ("command_delay_s", 2.0, "out of range [0, 1]"),
    ("thrust_rate_limit", -1.0, "out of range [0, 1000]"),
])
def test_bad_mpc_values_are_named(key, value, fragment):
    from noe.scenario import check_settings

    with pytest.raises(ConfigError, match=re.escape(fragment)):
        check_settings(scenario_from_dict({"mpc": {key: value}}))


@pytest.mark.slow
def test_summary_json_records_every_mpc_field(tmp_path):
    import json

    from click.testing import CliRunner

    from noe.cli import cli

    out = tmp_path / "run"
    result = CliRunner().invoke(cli, ["fly", "--start", "36.2894,-84.2291", "--goal", "36.2925,-84.2267",
                                      "--out", str(out), "--no-plots", "--quiet"])
    assert result.exit_code == 0, result.output
    recorded = json.loads((out / "summary.json").read_text())["settings"]["mpc"]
    assert {name for names in recorded.values() for name in names} == {f.name for f in fields(MPCConfig)}


def test_model_heave_gives_the_model_the_presets_rotor_outside_calm():
    """[mpc] model_heave: the MPC's vehicle loses thrust in a climb as the presets' rotor does (k_w of RotorAero,
    0.0456 s/m) under light/moderate/severe; in calm the vehicle is the model, so nothing changes; off by default."""
    from noe.mission import _model_params
    from noe.world.truth import RotorAero

    assert _model_params(scenario_from_dict({"world": {"preset": "moderate"}})).k_w == 0.0
    on = {"mpc": {"model_heave": True}}
    assert _model_params(scenario_from_dict({**on, "world": {"preset": "moderate"}})).k_w == RotorAero().thrust_per_mps
    assert _model_params(scenario_from_dict(on)).k_w == 0.0  # calm
