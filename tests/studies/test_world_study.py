"""The world study (issue 12's acceptance flights): its plan holds the issue's flights, its NEES band is the χ²
one, and a quick run (400 m flights, < 1 min) writes the report with the targets beside the measured numbers."""

import csv
import re

import numpy as np
import pytest
import scipy.stats

from noe.studies import load_study
from noe.studies import world as W
from noe.studies.sweep import _SAFE_KEY
from noe.world.truth import entry_bound_m


def test_the_full_plan_flies_the_issues_flights():
    parts = W._plan(quick=False)
    accept = parts["accept"]
    assert {(j["speed_kts"], j["world"]["seed"]) for j in accept} == {(v, s) for v in (10, 20) for s in range(1, 21)}
    world = {"preset": "moderate", "mean_wind_mps": 5.0, "truth_spread": 0.1}
    assert all(j["world"] == {**world, "seed": j["world"]["seed"]} and j["length_m"] is None for j in accept)
    assert all(j["entry"] == "level" for j in accept)  # the scenario as specified
    on_path = parts["accept_on_path"]  # the same flights entered on the path
    assert [(j["world"], j["speed_kts"]) for j in on_path] == [(j["world"], j["speed_kts"]) for j in accept]
    assert all(j["entry"] == "on_path" for j in on_path)
    severe = parts["severe"]
    assert {j["world"].get("mean_wind_mps") for j in severe} == {None, 5.0}
    assert {j["world"]["preset"] for j in severe} == {"severe"} and {j["speed_kts"] for j in severe} == {10, 20}
    assert {j["world"]["preset"] for j in parts["sweep"]} == set(W.SWEEP_PRESETS)
    assert {j["speed_kts"] for j in parts["sweep"]} == {10, 20, 30}
    assert all(j["world"]["gnss_outages"] == [[60.0, 70.0]] for j in parts["outage"])
    keys = [j["key"] for js in parts.values() for j in js]
    assert all(_SAFE_KEY.match(k) for k in keys)
    # a key names one flight: jobs shared between parts (severe at 10/20 kts in the sweep) are the same job
    by_key = {}
    for js in parts.values():
        for j in js:
            assert by_key.setdefault(j["key"], j) == j


def test_entry_bound_is_the_closed_form_on_a_plane():
    """entry_bound_m on a plane descending at γ: ideal actuators, e = v tanγ t − g t²/2 (max (v tanγ)²/2g
    at t = v tanγ/g); a pure rate limit r that has not yet cut the thrust to 0, e = v tanγ t − r t³/6 (max
    at t = √(2 v tanγ/r)); a delay d shifts the ideal cut by d: e = b t − g (t − d)²/2, max at t = b/g + d."""
    import math

    from noe.terrain import Ramp

    g, v, gam = 9.80665, 10.0, math.radians(20.0)
    ramp, b = Ramp(-gam, 0.0, 0.0), v * math.tan(gam)
    e, t = entry_bound_m(ramp, (0.0, 0.0), 0.0, v, g)
    assert e == pytest.approx(b * b / (2 * g), rel=1e-5) and t == pytest.approx(b / g, abs=1e-3)
    r = g  # the cut takes 1 s; the max comes at 0.86 s
    tm = math.sqrt(2 * b / r)
    e, t = entry_bound_m(ramp, (0.0, 0.0), 0.0, v, g, rate=r)
    assert tm < g / r and e == pytest.approx(b * tm - r * tm ** 3 / 6, rel=1e-4) and t == pytest.approx(tm, abs=2e-3)
    d = 0.05
    e, t = entry_bound_m(ramp, (0.0, 0.0), 0.0, v, g, delay_s=d)
    assert e == pytest.approx(b * (b / g + d) - b * b / (2 * g), rel=1e-4)
    east, _ = entry_bound_m(Ramp(-gam, math.pi / 2), (0.0, 0.0), math.pi / 2, v, g)  # heading along the fall
    assert east == pytest.approx(b * b / (2 * g), rel=1e-5)


def test_nees_band_is_the_chi_square_interval_of_the_mean():
    lo, hi = W.nees_band(1)
    assert (lo, hi) == pytest.approx((scipy.stats.chi2.ppf(0.025, 9), scipy.stats.chi2.ppf(0.975, 9)))
    lo, hi = W.nees_band(1000)
    # the mean of 1000 χ²(9) draws: 9 ± 1.96 √(18/1000) to first order
    assert lo == pytest.approx(9 - 1.96 * (18 / 1000) ** 0.5, abs=0.02)
    assert hi == pytest.approx(9 + 1.96 * (18 / 1000) ** 0.5, abs=0.02)


def test_nees_consistency_of_independent_draws():
    """20 flights × 139 independent χ²(9) draws (seeded): τ ≈ 1, the N/τ band is the χ² band of the pooled
    mean, and the across-flight mean is inside its band at ≈ 95 % of the times (139 times: ±3.7 % is 2σ)."""
    rng = np.random.default_rng(12)
    flights = [list(rng.chisquare(9, 139)) for _ in range(20)]
    c = W.nees_consistency(flights)
    # Sokal's τ ≈ 1; the batch-means τ (the band's) has a relative 1σ of √(2/19) = 0.32 from 20 flights
    assert c["samples"] == 2780 and c["tau_window"] == pytest.approx(1.0, abs=0.25)
    assert c["tau"] == max(c["tau_batch"], 1.0) and c["tau_batch"] == pytest.approx(1.0, abs=0.8)
    n = c["n_eff"]  # the χ² interval of the mean of N/τ draws
    assert c["band"] == pytest.approx((scipy.stats.chi2.ppf(0.025, 9 * n) / n, scipy.stats.chi2.ppf(0.975, 9 * n) / n))
    lo, hi = c["band"]
    assert lo < 9.0 < hi and hi - 9.0 == pytest.approx(1.96 * (18 / c["n_eff"]) ** 0.5, rel=0.05)
    assert c["per_time"]["band"] == pytest.approx(W.nees_band(20))
    assert c["per_time"]["inside"] == pytest.approx(0.95, abs=0.04)
    assert c["seed_t"]["ci"][0] < 9.0 < c["seed_t"]["ci"][1] and c["seed_t"]["p"] > 0.05


def test_nees_consistency_measures_the_correlation_time():
    """NEES = |z|² of a 9-dimensional Gaussian AR(1) z with coefficient a: χ²(9) marginals whose lag-k
    correlation is a^(2k) (for Gaussians corr(z_t², z_(t+k)²) = corr(z_t, z_(t+k))²), so the integrated
    autocorrelation time is (1 + a²)/(1 − a²): 4.56 for a = 0.8.  20 chains of 2000 samples: Sokal's estimate
    is within a few per cent of it (its window truncates the tail: biased low by ≈ a^(2M))."""
    rng = np.random.default_rng(3)
    a, n, r = 0.8, 2000, 20
    z = np.empty((n, r, 9))
    z[0] = rng.standard_normal((r, 9))
    for k in range(1, n):
        z[k] = a * z[k - 1] + np.sqrt(1 - a * a) * rng.standard_normal((r, 9))
    nees = (z ** 2).sum(axis=2)
    c = W.nees_consistency([list(nees[:, i]) for i in range(r)])
    assert c["tau_window"] == pytest.approx((1 + a * a) / (1 - a * a), rel=0.08)
    assert c["n_eff"] == pytest.approx(n * r / c["tau"])
    assert c["band"][0] < c["mean"] < c["band"][1]


def test_batch_means_tau_counts_a_slow_tail_the_window_misses():
    """NEES = |z|² with 7 fast AR(1) components (a = 0.5) and 2 slow ones (a = 0.995: the attitude errors that
    hold for minutes).  Each z_i² has lag-j correlation ρ_i^j, ρ_i = a_i², and the variance of the mean of k
    samples is (σ²/k)·τ_k with τ_k = mean over i of 1 + 2 Σ_(j<k) (1 − j/k) ρ_i^j (closed form: 43.4 for
    k = 2000; 45.6 for k → ∞).  The batch-means τ measures τ_k (within 20 %: 400 chains give a relative 1σ of
    ≈ 7 % on Gaussian means, more on these skewed ones); Sokal's window stops at ≈ 5τ(M) and returns about half."""
    rng = np.random.default_rng(5)
    n, r = 2000, 400
    a = np.array([0.5] * 7 + [0.995] * 2)
    z = np.empty((n, r, 9))
    z[0] = rng.standard_normal((r, 9))
    for k in range(1, n):
        z[k] = a * z[k - 1] + np.sqrt(1 - a * a) * rng.standard_normal((r, 9))
    nees = (z ** 2).sum(axis=2)
    j = np.arange(1, n)
    tau_k = float(np.mean([1 + 2 * np.sum((1 - j / n) * rho ** j) for rho in a * a]))
    assert tau_k == pytest.approx(43.4, abs=0.1)
    c = W.nees_consistency([list(nees[:, i]) for i in range(r)])
    assert c["tau"] == c["tau_batch"] == pytest.approx(tau_k, rel=0.2)
    assert c["tau_window"] < 0.6 * tau_k
    assert c["n_eff"] == pytest.approx(n * r / c["tau_batch"])


def test_quick_run_writes_targets_tables_and_figures(tmp_path):
    assert load_study("world") is W
    md = W.run(tmp_path / "world", workers=1, quick=True)
    text = md.read_text()
    assert text.startswith("## ") and "Quick mode" in text
    for heading in ("### 1.", "### 1b.", "### 2.", "### 3.", "### 4.", "### 5.", "### Cost"):
        assert heading in text
    assert "≤ 0.25 m" in text and "≤ 1.2 m" in text
    for link in re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text):
        assert (md.parent / link).is_file(), link
    rows = list(csv.DictReader((md.parent / "world.csv").open()))
    parts = W._plan(quick=True)
    assert len(rows) == sum(len(js) for js in parts.values())
    for r in rows:
        assert r["status"] == "reached_goal" or r["part"] == "ablation", r
        assert 0.0 <= float(r["agl_err_mean_abs_m"]) <= float(r["agl_err_max_abs_m"])
        assert float(r["min_clearance_m"]) > 0.0
    # the estimated flights report an estimate; the calm one flies with the true state
    est = {r["preset"]: r["est_rms_position_m"] for r in rows if r["part"] == "sweep"}
    assert est["calm"] == "" and 0.0 < float(est["moderate"]) < 1.0
    # part 4: the outage flight reports its horizontal error during the outage
    assert re.search(r"GNSS off from 20 to 30 s", text)


def test_climb_entry_bound_is_the_closed_form_on_a_rising_plane():
    """entry_bound_m(climb_to=T) on a plane rising at γ: ideal actuators, e = b t − (T − g) t²/2 (b = v tanγ;
    max b²/(2(T − g)) at t = b/(T − g)); a pure rate limit r from g, e = b t − r t³/6 (max at √(2b/r))."""
    import math

    from noe.terrain import Ramp

    g, v, gam, top = 9.80665, 15.0, math.radians(30.0), 3.5 * 9.80665
    ramp, b = Ramp(gam, 0.0, 0.0), v * math.tan(gam)
    e, t = entry_bound_m(ramp, (0.0, 0.0), 0.0, v, g, climb_to=top)
    assert e == pytest.approx(b * b / (2 * (top - g)), rel=1e-5) and t == pytest.approx(b / (top - g), abs=1e-3)
    r = 2 * g  # the presets' rate: 2 g/s; the max comes at 0.94 s, before the thrust tops out at 1.25 s
    tm = math.sqrt(2 * b / r)
    e, t = entry_bound_m(ramp, (0.0, 0.0), 0.0, v, g, rate=r, climb_to=top)
    assert tm < (top - g) / r and e == pytest.approx(b * tm - r * tm ** 3 / 6, rel=1e-4)
    flat, _ = entry_bound_m(Ramp(-gam, 0.0, 0.0), (0.0, 0.0), 0.0, v, g, climb_to=top)
    assert flat <= 0.0  # falling terrain asks for no climb: the vehicle only rises above its target
