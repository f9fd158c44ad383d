"""The first hour of a rig engineer (issue 35): what the command line says when a user mistypes,
repeats a run or points an output somewhere it cannot go. Each case was seen by a new user; each
assertion failed on main before the fix."""

from __future__ import annotations

import json
import math

import pytest

from monitor.cli import main


def stored(log, tmp_path, capsys):
    """`log` analyzed into a new store (its alarms' states and events), the output swallowed."""
    db = tmp_path / "a.db"
    assert (
        main(["analyze", str(log), "--gearbox", "scuffing-rig", "--db", str(db), "--out", str(tmp_path / "o"), "--no-report"])
        == 0
    )
    capsys.readouterr()
    return db


def test_a_mistyped_alarm_is_a_usage_error_with_the_name_it_meant(short_rig_log, tmp_path, capsys):
    # `alarms ack rms_hgh` exited 1 (the work failed) with no did-you-mean; DESIGN: usage errors are 2
    db = stored(short_rig_log, tmp_path, capsys)
    assert main(["alarms", "ack", "rms_hgh", "--db", str(db)]) == 2
    err = capsys.readouterr().err
    assert "no stored alarm 'rms_hgh' (did you mean 'rms_high'?)" in err
    assert main(["alarms", "show", "kurtosis_hi", "--db", str(db)]) == 2
    assert "(did you mean 'kurtosis_high'?)" in capsys.readouterr().err


def test_alarm_times_read_as_iso_8601_utc(short_rig_log, tmp_path, capsys):
    # `alarms show` printed "1739404824.000 s"; the simulated log starts at 2025-02-13T00:00:00Z
    # (monitor.offline.simulate's epoch, 1739404800 s), its first window ends 1 s later
    db = stored(short_rig_log, tmp_path, capsys)
    assert main(["alarms", "show", "rms_high", "--db", str(db)]) == 0
    out = capsys.readouterr().out
    assert "2025-02-13T00:00:01.000Z  suppress" in out and " s  " not in out


def test_analyzing_the_same_log_into_the_same_store_says_nothing_new_was_evaluated(short_rig_log, tmp_path, capsys):
    db = tmp_path / "a.db"
    args = ["analyze", str(short_rig_log), "--gearbox", "scuffing-rig", "--db", str(db), "--no-report"]
    assert main([*args, "--out", str(tmp_path / "o1")]) == 0
    first = capsys.readouterr().out
    assert "nothing new evaluated" not in first
    assert main([*args, "--out", str(tmp_path / "o2")]) == 0
    second = capsys.readouterr().out
    # 12 s in 1 s windows at 50 % overlap: 23 windows, all evaluated by the first run
    assert "nothing new evaluated: all 23 window(s) end at or before the last one the store (--db) evaluated" in second
    assert main([*args, "--out", str(tmp_path / "o3"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)["alarms"]
    assert (doc["windows_evaluated"], doc["windows_already_in_store"]) == (0, 23)


@pytest.mark.parametrize("where", ["a-file", "a-file/below", "/proc/gearwatch-nope"])
def test_an_output_folder_that_cannot_be_made_is_refused_before_the_work(short_rig_log, tmp_path, monkeypatch, capsys, where):
    # it failed after the whole analysis, naming .a-file.partial-XXXX/features.parquet
    import monitor.offline.analyze as offline

    monkeypatch.chdir(tmp_path)
    (tmp_path / "a-file").write_text("not a folder")
    monkeypatch.setattr(offline, "run_analysis", lambda *a, **k: pytest.fail("the analysis ran before --out was checked"))
    assert main(["analyze", str(short_rig_log), "--gearbox", "scuffing-rig", "--out", where]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"error: --out {where}: ") and "partial" not in err
    assert ("is a file" in err) if where.startswith("a-file") else ("cannot write in /proc" in err)
    assert not list(tmp_path.glob(".*partial*")) and not list(tmp_path.glob(".gearwatch-write-check-*"))


def test_config_check_names_the_keys_the_twin_would_need(tmp_path, capsys):
    # it said "4 key(s) the twin would need are not given" and named them only with --json
    cfg = tmp_path / "new.toml"
    assert main(["config", "new"]) == 0
    cfg.write_text(capsys.readouterr().out)
    assert main(["config", "check", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "4 key(s) the twin would need are not given" in out
    for section in ("geometry", "material", "operating", "dynamics"):
        assert f"new.toml: [{section}] = (missing): expected a table (section) (needed by twin and simulate)" in out


def test_an_empty_log_is_called_empty(tmp_path, capsys):
    # "starts with b'', not the MCAP magic"
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert main(["inspect", str(empty)]) == 1
    assert "empty.mcap at byte 0: the file is empty (0 bytes)" in capsys.readouterr().out


def test_a_speed_range_error_gives_an_example_in_rpm(capsys):
    # twin sweep --range is in rpm; its error's example was paper c's dimensionless 0.5:3.0:400
    with pytest.raises(SystemExit) as exc:
        main(["twin", "sweep", "--gearbox", "scuffing-rig", "--torque-nm", "20", "--range", "1:2"])
    assert exc.value.code == 2
    assert "'1:2': expected A:B:N, for example 300:3000:100 (rpm)" in capsys.readouterr().err


def test_csv_beside_the_parquet_holds_the_same_table(short_rig_log, tmp_path, capsys):
    # issue 35: people open results in a spreadsheet
    import pandas as pd

    out = tmp_path / "o"
    assert main(["analyze", str(short_rig_log), "--gearbox", "scuffing-rig", "--out", str(out), "--csv", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["outputs"]["csv"] == str(out / "features.csv")
    parquet, csv = pd.read_parquet(out / "features.parquet"), pd.read_csv(out / "features.csv")
    assert list(csv.columns) == list(parquet.columns) and len(csv) == len(parquet) == 23
    pd.testing.assert_series_equal(csv["accel_pinion.rms"], parquet["accel_pinion.rms"], check_exact=False, rtol=1e-15)


def test_no_report_writes_the_same_tables_and_summary_and_no_report(short_rig_log, tmp_path, capsys):
    # a batch run or a --fail-on gate needs the tables and the exit code; the report's figures were
    # 80 % of a short log's analyze time (2.9 of 3.6 s for a 2 s demo log, measured)
    import pandas as pd

    args = ["analyze", str(short_rig_log), "--gearbox", "scuffing-rig", "--json"]
    assert main([*args, "--out", str(tmp_path / "full")]) == 0
    full = json.loads(capsys.readouterr().out)
    assert main([*args, "--out", str(tmp_path / "bare"), "--no-report"]) == 0
    bare = json.loads(capsys.readouterr().out)
    assert sorted(p.name for p in (tmp_path / "bare").iterdir()) == ["features.parquet", "summary.json"]
    assert "report" not in bare["outputs"] and full["outputs"]["report"] == str(tmp_path / "full" / "report.html")
    assert {k: v for k, v in bare.items() if k != "outputs"} == {k: v for k, v in full.items() if k != "outputs"}
    pd.testing.assert_frame_equal(pd.read_parquet(tmp_path / "bare" / "features.parquet"),
                                  pd.read_parquet(tmp_path / "full" / "features.parquet"))  # fmt: skip
    assert main([*args[:-1], "--out", str(tmp_path / "text"), "--no-report"]) == 0
    assert "report:   none (--no-report)" in capsys.readouterr().out


def test_simulate_outside_the_configs_envelope_warns(tmp_path, capsys):
    # oil at 120 degC and 200 N*m were accepted without a word; the scuffing rig's [operating]
    # ranges are 0-1500 rpm, 0-120 N*m on the pinion, oil 20-100 degC
    args = ["simulate", "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--duration-s", "1"]
    assert main([*args, "--torque-nm", "200", "--oil-temp-c", "40:120", "--out", str(tmp_path / "a.mcap")]) == 0
    err = capsys.readouterr().err
    assert "warning: pinion torque 200 N·m is outside [operating] torque_range_nm 0-120 N·m on the pinion" in err
    assert "warning: oil temperature 120 °C is outside [operating] oil_temp_range_c 20-100 °C" in err
    assert "pinion 1200 rpm, pinion torque 200 N·m" in err  # the output names the shaft
    assert main([*args, "--torque-nm", "20", "--oil-temp-c", "40:80", "--out", str(tmp_path / "b.mcap")]) == 0
    assert "warning" not in capsys.readouterr().err


def test_inspect_says_when_a_log_starts(short_rig_log, tmp_path, capsys):
    # inspect gave relative times only; the simulated rig log starts at 2025-02-13T00:00:00Z
    # (monitor.offline.simulate.RUN_EPOCH_NS) and a bare CSV column has no date of its own
    import numpy as np

    assert main(["inspect", str(short_rig_log)]) == 0
    assert capsys.readouterr().out.splitlines()[0].endswith("12.000 s, from 2025-02-13T00:00:00.000Z")
    column = tmp_path / "col.csv"
    np.savetxt(column, np.sin(np.arange(40000) / 10.0))
    assert main(["inspect", str(column), "--rate-hz", "20000"]) == 0
    assert capsys.readouterr().out.splitlines()[0].endswith("2.000 s, times relative to the log's start")


def test_a_gear_verdict_line_names_what_the_other_windows_said():
    # "none (... 79 of 119 windows)" hid the 40 windows that said otherwise (the counts as the summary
    # holds them, monitor.offline.summary: windows per verdict of features.gear_diagnosis.GEAR_VERDICTS)
    import io

    from monitor.cli.analyze import print_summary

    gear = {"tsa_on": "the pinion shaft (16 teeth)", "verdict": "none", "medians": {"fm4": 3.1},
            "windows": {"none": 79, "distributed wear": 27, "localized tooth fault": 13}}  # fmt: skip
    out = io.StringIO()
    print_summary({"channels": {"accel_pinion": {"indicators": {}, "gears": {"pinion": gear}}}}, out)
    line = next(x for x in out.getvalue().splitlines() if "gear, the pinion shaft" in x)
    assert line.endswith("none (FM4 median 3.10; 79 of 119 windows; the others: distributed wear 27, localized tooth fault 13)")


def test_the_twin_commands_name_the_shaft_of_their_torque(capsys):
    # simulate's --torque-nm is the pinion's, the twin commands' the gear's, and their text did not
    # say which; the scuffing rig's ratio is 27/16, so 20 N*m on the gear is 11.85 N*m on the pinion
    assert main(["twin", "response", "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--torque-nm", "20"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert first.startswith("scuffing-rig at pinion 1200 rpm, gear torque 20 N·m (pinion 11.85 N·m): mesh 320.0 Hz")
    assert main(["twin", "modes", "--gearbox", "scuffing-rig", "--torque-nm", "20"]) == 0
    assert "at gear torque 20 N·m (pinion 11.85 N·m): k_mesh" in capsys.readouterr().out


def test_an_unknown_option_is_named_by_its_command_with_the_one_it_meant(capsys):
    # `analyze ... --fail alert` got the top-level usage ("gearwatch: error: unrecognized arguments")
    with pytest.raises(SystemExit) as exc:
        main(["analyze", "x.mcap", "--gearbox", "scuffing-rig", "--fail", "alert"])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "gearwatch analyze: error: unrecognized arguments: --fail alert (--fail: did you mean --fail-on?)" in err
    assert "usage: gearwatch analyze" in err
    with pytest.raises(SystemExit):
        main(["alarms", "ack", "rms_high", "--db", "a.db", "--nte", "checked"])
    assert "gearwatch alarms ack: error: unrecognized arguments: --nte checked (--nte: did you mean --note?)" in (
        capsys.readouterr().err
    )


def test_the_reports_summary_has_the_twins_line(short_rig_log, tmp_path, capsys):
    # the command line said what the twin found; the report's Summary did not
    out = tmp_path / "o"
    assert main(["analyze", str(short_rig_log), "--gearbox", "scuffing-rig", "--out", str(out)]) == 0
    printed = next(x for x in capsys.readouterr().out.splitlines() if x.startswith("twin (Kalman filter over"))
    html = (out / "report.html").read_text()
    summary = html[html.index("<section id='summary'>") : html.index("</section>")]
    import html as html_text

    assert f"<li>{html_text.escape('T' + printed[1:])}.</li>" in summary


@pytest.mark.parametrize("key", ["on_delay_s", "off_delay_s", "startup_s", "rate_window_s"])
def test_a_duration_the_engine_cannot_represent_is_refused_by_config_check(tmp_path, capsys, key):
    # issue 34: on_delay_s = 1e10 passed config check, then the service stopped on an int64
    # overflow of frame time (ns since 1970 end in 2262); the bound is monitor.alarms.rules.MAX_DURATION_S
    from monitor.alarms.rules import MAX_DURATION_S
    from monitor.config import builtin_configs

    shipped = builtin_configs()["scuffing-rig"].read_text()
    probe = '\n[alarms.probe]\nindicator = "rms"\nchannel = "accel_pinion"\nalert_high = 9.0\n'
    cfg = tmp_path / "long.toml"
    cfg.write_text(shipped + probe + f"{key} = 1e10\n")
    assert main(["config", "check", str(cfg)]) == 2
    out = capsys.readouterr().out
    assert f"long.toml: [alarms.probe] {key} = 10000000000.0: expected a number " in out and "<= 1e+09 s" in out
    cfg.write_text(shipped + probe + f"{key} = {MAX_DURATION_S:g}\n")
    assert main(["config", "check", str(cfg)]) == 0
    capsys.readouterr()


def test_a_shelf_longer_than_the_engine_represents_is_a_usage_error(short_rig_log, tmp_path, capsys):
    db = stored(short_rig_log, tmp_path, capsys)
    with pytest.raises(SystemExit) as exc:
        main(["alarms", "shelve", "rms_high", "--db", str(db), "--for-s", "1e300"])
    assert exc.value.code == 2 and "--for-s: must be at most 1e+09 s (got 1e300)" in capsys.readouterr().err
    assert main(["alarms", "shelve", "rms_high", "--db", str(db), "--for-s", "3600"]) == 0


def test_the_temperature_table_does_not_mix_torque_levels(tmp_path, capsys):
    # a 100 N*m episode in a 20 N*m run: its windows were averaged into the per-temperature table
    # and the 40 K fit. The shipped config's comments give the simulated rig's levels: RMS about
    # 5.1 m/s^2 at 80 degC / 20 N*m, 10.1-10.5 at 100 N*m.
    log = tmp_path / "episode.mcap"
    sim = ["simulate", "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--torque-nm", "20", "--oil-temp-c", "40:80"]
    assert main([*sim, "--duration-s", "36", "--episode", "12:22:100", "--out", str(log)]) == 0
    capsys.readouterr()
    assert main(["analyze", str(log), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o"), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    entry = doc["temperature_steps"]["channels"]["accel_pinion"]
    assert entry["torque_class_nm"] == pytest.approx([20.0, 20.0], abs=0.5)
    assert all(r["rms"] < 6.0 for r in entry["steps"])  # no 100 N*m window in it
    heavy = [c for c in entry["by_torque"] if c["torque_nm"][0] > 90]
    assert len(heavy) == 1 and all(r["rms"] > 9.0 for r in heavy[0]["steps"])
    assert sum(c["windows"] for c in entry["by_torque"]) == doc["frames"]
    assert sum(r["windows"] for r in entry["steps"]) == next(c["windows"] for c in entry["by_torque"] if c["torque_nm"][0] < 25)


def test_twin_response_names_its_excitation_and_what_the_rig_simulator_gives_there(tmp_path, capsys):
    # issue 35: `twin response` said 7.41 m/s² RMS where a simulated rig log held 4.40, with nothing
    # explaining it. The two run different excitations of the same 8-DOF pair: the loaded tooth
    # contact (paper a's), and the rig simulator's smooth mesh (contact-ratio stiffness, 2 µm TE)
    assert main(["twin", "response", "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--torque-nm", "33.75", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["pinion_torque_nm"] == pytest.approx(20.0)  # 33.75 N·m on the gear of the 16/27 pair
    rig = doc["rig_simulator"]
    assert doc["excitation"] == "the loaded tooth contact" and rig["excitation"].startswith("the smooth mesh")
    assert doc["housing_accel_rms_m_s2"] > 1.5 * rig["housing_accel_rms_m_s2"]  # measured 7.41 against 4.05
    # the claim checked on the other path: a simulated log at that point, oil at the thermal path's
    # 20 °C set-up temperature (the reference stiffness), through the feature extractor; the sensor's
    # 0.25 m/s² of white noise (RigRunSpec.noise_rms) adds in quadrature. Measured 4.090 against 4.057
    log = tmp_path / "r.mcap"
    sim = ["simulate", "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--torque-nm", "20", "--oil-temp-c", "20:20"]
    assert main([*sim, "--duration-s", "4", "--out", str(log)]) == 0
    assert main(["analyze", str(log), "--gearbox", "scuffing-rig", "--out", str(tmp_path / "o"), "--no-report", "--json"]) == 0
    measured = json.loads(capsys.readouterr().out)["channels"]["accel_pinion"]["rms_mean"]
    assert measured == pytest.approx(math.hypot(rig["housing_accel_rms_m_s2"], 0.25), rel=0.03)
    assert main(["twin", "response", "--gearbox", "scuffing-rig", "--speed-rpm", "1200", "--torque-nm", "33.75"]) == 0
    assert "the rig simulator (simulate --model twin) and the Kalman twin run the smooth mesh" in capsys.readouterr().out


def test_a_heavy_episode_is_not_read_as_wear_against_a_light_baseline(tmp_path, capsys):
    # issue 35: a 100 N·m episode against a 20 N·m baseline read as "distributed wear" in 39 pinion
    # and 27 gear windows, with --baseline too. Measured on main before the fix (this scenario,
    # 40 s with a 10-30 s episode): 39 pinion / 18 gear windows against the baseline log
    from monitor.config import builtin_configs, load_config
    from monitor.offline.simulate import Episode, rig_run_spec, simulate_to_log

    cfg = load_config(builtin_configs()["scuffing-rig"])
    base, run = tmp_path / "base.mcap", tmp_path / "run.mcap"
    simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(60.0, 60.0), duration_s=10.0, seed=5),
                    base, model="twin")  # fmt: skip
    simulate_to_log(cfg, rig_run_spec(cfg, speed_rpm=1200.0, torque_nm=20.0, oil_temp_c=(60.0, 60.0), duration_s=24.0, seed=6),
                    run, model="twin", episode=Episode(8.0, 18.0, 100.0))  # fmt: skip
    args = ["analyze", str(run), "--gearbox", "scuffing-rig", "--no-report", "--json"]
    for extra in ([], ["--baseline", str(base)]):
        assert main([*args, "--out", str(tmp_path / f"o{len(extra)}"), *extra]) == 0
        gears = json.loads(capsys.readouterr().out)["channels"]["accel_pinion"]["gears"]
        for shaft in ("pinion", "gear"):
            assert gears[shaft]["windows"]["distributed wear"] == 0, (extra, shaft, gears[shaft])
        # against the 20 N·m run, the 100 N·m windows have no healthy baseline at their load: said, not judged
        # (the episode's 1 s windows at 50 % overlap lying wholly at 100 N·m: about 19)
        unjudged = gears["pinion"]["windows_without_baseline_at_their_load"]
        assert (15 <= unjudged <= 21) if extra else unjudged == 0


@pytest.mark.parametrize("case", ["missing log", "bad config"])
def test_a_command_that_cannot_start_fails_before_compiling_its_kernels(short_rig_log, tmp_path, monkeypatch, capsys, case):
    # on a fresh machine `analyze missing.mcap` compiled its kernel set for 30 s, then said "no such
    # file"; the same for a mistyped --gearbox. A fresh kernel cache, compiling ahead as a user's would
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "kernels"))
    monkeypatch.setenv("GEARWATCH_COMPILE_AHEAD", "1")
    log, cfg, code = {"missing log": (tmp_path / "missing.mcap", "scuffing-rig", 1),
                      "bad config": (short_rig_log, "scuffing-rgi", 2)}[case]  # fmt: skip
    assert main(["analyze", str(log), "--gearbox", cfg, "--out", str(tmp_path / "o"), "--no-report"]) == code
    err = capsys.readouterr().err
    assert "compiling" not in err and err.startswith("error: "), err
    assert not list((tmp_path / "kernels").glob("gearwatch-compiled-*"))
