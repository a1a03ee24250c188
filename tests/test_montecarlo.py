"""Monte Carlo: the robot variations reach the plant, draws are reproducible from the seed
alone, and a small campaign on a 2-worker LocalCluster writes a table and a summary that
agree with each other; one seed rerun alone reproduces its row."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from diablo_drake.analysis import montecarlo as mc

DURATION = 1.0


def _built(**robot_fields):
    """The standing diagram (constant commands at 0.2 m) with these ``robot.*`` fields."""
    from diablo_drake.config import load_config
    from diablo_drake.diagram import build_diablo_diagram

    return build_diablo_diagram(load_config({"robot": robot_fields}, warn=False))


def test_head_variation_changes_the_plant_as_asked():
    """The variation is baked into the model at build time: against the nominal build."""
    def mass_properties(built):
        plant_context = built.plant.CreateDefaultContext()
        head = built.robot.head
        return (head.get_mass(plant_context), built.plant.CalcTotalMass(plant_context),
                head.CalcCenterOfMassInBodyFrame(plant_context))

    nominal = _built()
    built = _built(head_mass_scale=1.2, head_com_offset_m=[0.02, -0.01, 0.0])
    m0, total0, com0 = mass_properties(nominal)
    m, total, com = mass_properties(built)
    assert built.robot.head.default_mass() == pytest.approx(m)
    assert m == pytest.approx(1.2 * m0)
    assert total == pytest.approx(total0 + 0.2 * m0)
    np.testing.assert_allclose(com - com0, [0.02, -0.01, 0.0], atol=1e-12)


@pytest.mark.parametrize("mu", [0.3, 0.8, 1.2])
def test_wheel_friction_is_the_pairs_combined_coefficient(mu):
    from diablo_drake.model.terrain import TERRAIN_FRICTION

    built = _built(wheel_friction=mu)
    inspector = built.scene_graph.model_inspector()
    ground_s, ground_d = TERRAIN_FRICTION
    for side in ("left", "right"):
        for gid in built.plant.GetCollisionGeometriesForBody(built.robot.leg(side).wheel_link):
            f = inspector.GetProximityProperties(gid).GetProperty("material",
                                                                  "coulomb_friction")
            # Drake's combination rule for a pair: 2 a b / (a + b)
            d = f.dynamic_friction()
            s = f.static_friction()
            assert 2 * d * ground_d / (d + ground_d) == pytest.approx(mu)
            assert 2 * s * ground_s / (s + ground_s) == pytest.approx(mu * ground_s / ground_d)


def test_draws_are_deterministic_and_inside_the_ranges():
    draws = [mc.draw(s, 2.0) for s in range(20)]
    assert draws == [mc.draw(s, 2.0) for s in range(20)]
    assert len({d.head_mass_scale for d in draws}) == 20
    for d in draws:
        lo, hi = mc.RANGES["head_mass_scale"]
        assert lo <= d.head_mass_scale <= hi
        assert all(abs(c) <= 0.02 for c in d.head_com_offset_m)
        assert 0.3 <= d.wheel_friction <= 1.2 and 0.5 <= d.imu_noise_scale <= 3.0
        assert 0.0 <= d.sensor_delay_s <= 0.010
        assert all(0.9 <= s <= 1.1 for s in d.motor_torque_scale)
        assert np.hypot(*d.push_force_n[:2]) <= 60.0 and 0.5 <= d.push_t_s <= 1.5


def _read(path):
    with open(path) as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    out = tmp_path_factory.mktemp("mc") / "runs.csv"
    run = subprocess.run([sys.executable, "-m", "diablo_drake", "montecarlo", "balance",
                          "--n", "8", "--workers", "2", "--duration", str(DURATION),
                          "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-2000:]
    return out, run


def test_campaign_table_and_summary_agree(campaign):
    out, run = campaign
    rows = _read(out)
    assert [int(r["seed"]) for r in rows] == list(range(8))
    for r in rows:  # drawn columns are the draw of that seed
        d = mc.draw(int(r["seed"]), DURATION).columns()
        for key, value in d.items():
            assert float(r[key]) == pytest.approx(value, rel=1e-12), key
        success = r["fell"] == "False" and r["safe_mode_entered"] == "False" \
            and r["simulator_error"] == ""
        assert (r["success"] == "True") == success
        assert r["torques_finite"] == "True"
    summary = json.loads(out.with_name(out.name + ".summary.json").read_text())
    assert summary["runs"] == 8 and summary["complete"] is True
    assert not out.with_name(out.name + ".partial").exists()  # streamed, then renamed
    assert summary["success_rate"] == pytest.approx(
        sum(r["success"] == "True" for r in rows) / 8)
    for key in ("max_abs_pitch_rad", "max_abs_wheel_torque_nm"):
        values = [float(r[key]) for r in rows]
        for p in mc.PERCENTILES:
            assert summary["percentiles"][key][f"p{p}"] == pytest.approx(
                np.percentile(values, p))
    assert "success" in run.stdout and "8/8 runs" in run.stderr


def test_one_seed_alone_reproduces_its_row(campaign):
    from diablo_drake.scenarios.config import load_scenario

    out, _ = campaign
    row = _read(out)[5]
    again = mc.run_one(load_scenario("balance", warn=False), 5, DURATION)
    for key, value in again.items():
        if key == "wall_time_s":
            continue
        expected = "" if value is None else str(value)
        if isinstance(value, float):
            assert float(row[key]) == pytest.approx(value, rel=1e-12, abs=1e-15), key
        else:
            assert row[key] == expected, key


@pytest.mark.parametrize("args, message", [
    (["--n", "0"], "--n=0"),
    (["--n", "2", "--out", "x.parquet"], "pyarrow"),
    (["--n", "2", "--out", "/no/such/dir/x.csv"], "does not exist"),
])
def test_bad_arguments_exit_2(args, message):
    pytest.importorskip("dask.distributed")
    if "pyarrow" in message:
        try:
            import pyarrow  # noqa: F401

            pytest.skip("pyarrow is installed")
        except ImportError:
            pass
    run = subprocess.run([sys.executable, "-m", "diablo_drake", "montecarlo", "balance", *args],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2 and message in run.stderr


def test_a_software_error_is_counted_apart_not_as_a_fall(monkeypatch, tmp_path):
    """The worker in-process, its simulation replaced: seed 2 raises (a bug), seed 3 falls."""
    def simulate(scenario, d, duration_s):
        if d.seed == 2:
            raise KeyError("planted")
        m = dict.fromkeys(mc.METRICS)
        m.update(fell=d.seed == 3, safe_mode_entered=False, torques_finite=True,
                 max_abs_pitch_rad=0.01 * d.seed, wall_time_s=1.0)
        return m

    monkeypatch.setattr(mc, "simulate_run", simulate)
    rows = [mc.run_one(None, seed, DURATION) for seed in range(4)]
    bad = rows[2]
    assert bad["error"] == "KeyError: 'planted'"
    assert bad["fell"] is None and bad["success"] is False
    assert all(bad[k] is None for k in mc.METRICS)
    assert bad.keys() == rows[0].keys()
    assert [r["error"] for r in rows] == [None, None, bad["error"], None]
    assert rows[3]["fell"] is True and rows[0]["success"] is True

    summary = mc.summarize(rows, "balance", DURATION)
    assert summary["errors"] == 1 and summary["error_seeds"] == [2]
    assert summary["fell_rate"] == pytest.approx(1 / 3)  # over the 3 runs without error
    assert summary["success_rate"] == pytest.approx(2 / 4)  # an error is not a success
    assert summary["all_torques_finite"] is True
    assert summary["percentiles"]["max_abs_pitch_rad"]["p50"] == pytest.approx(0.01)
    text = mc.format_summary(summary, rows)
    assert "software errors: 1" in text and "seeds 2: KeyError: 'planted'" in text

    mc.write_table(rows, tmp_path / "runs.csv")
    row = _read(tmp_path / "runs.csv")[2]
    assert row["error"] == "KeyError: 'planted'" and row["fell"] == ""
    assert _read(tmp_path / "runs.csv")[0]["error"] == ""


def test_multiline_error_messages_take_one_line():
    assert mc.error_line(RuntimeError("first\nsecond")) == "RuntimeError: first"
    assert mc.error_line(ValueError()) == "ValueError"
