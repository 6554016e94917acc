"""Our master against libcosim (libcosimpy 0.0.6, libcosim 0.11.2) on the same FMUs: the
config exported as an OSP system structure (cosim.interop.osp), run in libcosim in a subprocess
(cosim.interop.libcosim), compared row by row with our results.csv.

libcosim's fixedStep is Jacobi with decimation, our ``delay = 1``: the gates are equal at
every controller sample and every other value agrees to round-off. Measured in full
precision (the master's rows kept as floats, not through the CSV): vsi-rl-fcs-delay over
0.04 s, max |d i| = 3.9e-13 A (plant at Ts/4) and 2.8e-13 A (plant at Ts); the PMSM drive
(pmsm-steady, speed PI at 1 ms) over 0.02 s, max |d i| = 4.5e-13 A, |d Te| = 7.9e-13 N m.
The cause is the step length libcosim hands the FMUs, double(t + h) - double(t), a few
ulps off ours. Through results.csv (12 significant digits) the differences seen are the
CSV's rounding, at most 5e-12 relative; hence rtol = 1e-11 below, and atol = 1e-11 for
values crossing zero (25 times the full-precision difference).
"""
from __future__ import annotations

import re
import tomllib

import numpy as np
import pytest

pytest.importorskip("libcosimpy", reason="libcosimpy (the test extra) is not importable",
                    exc_type=ImportError)

from cosim import experiment  # noqa: E402
from cosim.interop import osp
from cosim.cli import main  # noqa: E402
from cosim.engine.errors import ConfigError, CosimError  # noqa: E402
from cosim.interop.libcosim import run_libcosim  # noqa: E402
from cosim.engine.recorder import read_csv  # noqa: E402

RTOL = 1e-11   # results.csv keeps 12 significant digits: rounding <= 5e-12 relative
ATOL = 1e-11   # values near zero: 25 x the full-precision difference (3.9e-13 A)
GATES = ("ctrl.Sa", "ctrl.Sb", "ctrl.Sc")


def _ours(cfg, out):
    experiment.run(cfg, out, plots=False)
    cols, data = read_csv(out / "results.csv")
    return {c: data[:, i] for i, c in enumerate(cols)}


def _both(cfg, tmp_path):
    """(ours, libcosim's on our rows, the libcosim result) for one config."""
    mds = experiment.prepare(cfg)
    xml = osp.export_osp(cfg, mds, tmp_path / "osp")
    ours = _ours(cfg, tmp_path / "ours")
    names = [c for c in ours if c != "time"]
    lc = run_libcosim(xml.parent, cfg.t(cfg.stop), names)
    k = np.rint(ours["time"] / lc.info["base_step_s"]).astype(int)
    np.testing.assert_allclose(lc["time"][k], ours["time"], rtol=0, atol=1e-15)
    assert lc["time"][-1] == pytest.approx(cfg.t(cfg.stop), abs=1e-15)
    return ours, {c: lc[c][k] for c in names}, lc


def _assert_same(ours, theirs):
    """Integer variables (gates, counters, mode) equal; Real ones to round-off."""
    for c, x in ours.items():
        if c == "time":
            continue
        if theirs[c].dtype.kind == "i":
            np.testing.assert_array_equal(theirs[c], x, err_msg=c)
        else:
            np.testing.assert_allclose(theirs[c], x, rtol=RTOL, atol=ATOL, err_msg=c)


def _pmsm(name, stop, speed_delay=1):
    """A PMSM drive scenario without its events (an OSP file has none), the speed PI at
    ``delay = speed_delay``."""
    path = experiment.scenario_files()[name]
    raw = tomllib.loads(path.read_text())
    raw.pop("events", None)
    raw["variables"]["stop_time"] = stop
    for f in raw["fmus"]:
        if f["name"] == "speed":
            f["delay"] = speed_delay
    return experiment.from_dict(raw, str(path), [], path.parent)


# -- paper 002: FCS-MPC with a one-sample delay ------------------------------------------
@pytest.mark.parametrize("plant_step", [None, 100e-6], ids=["plant-Ts/4", "plant-Ts"])
def test_fcs_mpc_delay_loop_matches_master(tmp_path, built, plant_step):
    sets = ["stop_time=0.04"] + ([f"plant_step={plant_step!r}"] if plant_step else [])
    cfg = experiment.load("vsi-rl-fcs-delay", sets)
    ctrl, plant = cfg.fmu("ctrl"), cfg.fmu("plant")
    assert ctrl.delay == 1 and cfg.variables["two_step"] is True  # what the scenario says
    assert plant.step == (ctrl.step if plant_step else ctrl.step // 4)
    ours, theirs, lc = _both(cfg, tmp_path)
    assert lc.info["steps_s"] == pytest.approx({"plant": cfg.t(plant.step), "ctrl": cfg.t(ctrl.step)})
    at_k = np.flatnonzero(np.rint(ours["time"] / cfg.t(plant.step)) % (ctrl.step // plant.step) == 0)
    assert len(at_k) == 401  # t_k = k Ts, k = 0..400
    for g in GATES:
        np.testing.assert_array_equal(theirs[g][at_k], ours[g][at_k], err_msg=g)
    assert np.count_nonzero(np.diff(ours["ctrl.Sa"][at_k])) > 20  # the gates do switch
    _assert_same(ours, theirs)


# -- paper 000: the PMSM drive, current MPC at 12.5 us under a speed PI at 1 ms -----------
@pytest.mark.parametrize("name", ["pmsm-steady", "pmsm-speed-reversal"])
def test_pmsm_drive_multirate_matches_master(tmp_path, built, name):
    """pmsm-steady has no events; pmsm-speed-reversal's (0.12 s, 0.22 s) are dropped, as an
    OSP file has none and the run is cut to 0.02 s. The speed PI runs at ``delay = 1``
    here (the scenarios' 0 cannot be expressed in libcosim)."""
    cfg = _pmsm(name, 0.02)
    assert cfg.fmu("speed").step == 80 * cfg.fmu("ctrl").step == 80 * cfg.fmu("plant").step
    ours, theirs, lc = _both(cfg, tmp_path)
    assert lc.info["steps_s"]["speed"] == pytest.approx(1e-3, rel=1e-12)
    for g in GATES:
        np.testing.assert_array_equal(theirs[g], ours[g], err_msg=g)
    _assert_same(ours, theirs)
    if name == "pmsm-steady":
        # the speed loop is live (not saturated): Te_ref takes a new value at every 1 ms sample
        te = ours["speed.Te_ref"]
        changes = ours["time"][1:][np.diff(te) != 0]
        assert len(changes) >= 15
        np.testing.assert_allclose(changes / 1e-3, np.round(changes / 1e-3), atol=1e-9)
        # a one-sample shift of the slow loop shows: our delay = 0 is another trajectory
        d0 = _ours(_pmsm(name, 0.02, speed_delay=0), tmp_path / "ours_d0")
        assert np.max(np.abs(d0["plant.ia"] - theirs["plant.ia"])) > 0.1


# -- what an OSP file cannot say ---------------------------------------------------------
def _raw(name):
    from cosim.engine.config import read_chain

    return read_chain(experiment.scenario_files()[name], experiment.extended)[0]   # what it extends merged in


def _cfg(raw, name="edited.toml", sets=()):
    return experiment.from_dict(raw, name, list(sets), experiment.PAPERS_DIR)  # built-in FMUs only


def test_linear_transformation_on_a_real_link_matches_master(tmp_path, built):
    """A Real connection with factor/offset becomes an OSP LinearTransformation function:
    libcosim applies it at the transfer, as our master does (no extra delay)."""
    raw = _raw("vsi-rl-fcs-delay")
    raw["variables"]["stop_time"] = 0.02
    raw["connections"][3].update(factor=1.5, offset=0.25)  # plant.ia -> ctrl.ia, a biased sensor
    cfg = _cfg(raw)
    ours, theirs, lc = _both(cfg, tmp_path)
    text = (tmp_path / "osp" / osp.FILE_NAME).read_text()
    assert 'factor="1.5" offset="0.25"' in text and "<SignalConnection>" in text
    for g in GATES:
        np.testing.assert_array_equal(theirs[g], ours[g], err_msg=g)
    _assert_same(ours, theirs)
    plain = _ours(experiment.load("vsi-rl-fcs-delay", ["stop_time=0.02"]), tmp_path / "plain")
    assert np.max(np.abs(plain["plant.ia"] - ours["plant.ia"])) > 0.5   # the transformation acts


@pytest.mark.parametrize("key,value", [("factor", 2.0), ("offset", 0.5)])
def test_export_refuses_linear_transformation_on_integers(tmp_path, built, key, value):
    raw = _raw("vsi-rl-fcs-delay")
    raw["connections"][0][key] = value  # ctrl.Sa -> plant.Sa, Integer
    cfg = _cfg(raw)
    mds = experiment.prepare(cfg)
    with pytest.raises(ConfigError, match=rf"connections\[0\]\.{key}: .*Real signals only"):
        osp.export_osp(cfg, mds, tmp_path / "osp")
    assert not (tmp_path / "osp").exists()


def test_export_refuses_type_conversion(tmp_path, built):
    raw = _raw("vsi-rl-fcs-delay")
    raw["connections"][3]["from"] = "plant.n_on_S1"  # Integer -> Real ctrl.ia: ours converts
    cfg = _cfg(raw)
    mds = experiment.prepare(cfg)
    with pytest.raises(ConfigError, match=r"connections\[3\]: plant.n_on_S1 \(Integer\) -> ctrl.ia \(Real\)"):
        osp.check_osp(cfg, mds)


def test_export_refuses_steps_libcosim_would_change(tmp_path, built):
    # 100 us is not a multiple of a 40 us base step: libcosim would run ctrl at 80 us
    cfg = experiment.load("vsi-rl-fcs-delay", ["plant_step=40e-6", "record_step=40e-6"])
    with pytest.raises(ConfigError, match=r"fmus\[1\]\.step: ctrl's step 0\.0001 s is not a whole multiple"):
        osp.check_osp(cfg, experiment.prepare(cfg))
    # all multiples of the 12.5 us base, but ctrl (25 us) and speed (1.0125 ms) do not nest
    raw = _raw("pmsm-steady")
    raw["variables"].update(Ts=25e-6, Ts_speed=1.0125e-3)
    raw["fmus"][0]["step"] = 12.5e-6
    cfg = _cfg(raw)
    with pytest.raises(ConfigError, match=r"connections\[0\]: speed .* ctrl .* do not nest.* every 0\.002025 s"):
        osp.check_osp(cfg, experiment.prepare(cfg))


def test_delay0_is_a_note_and_not_in_the_file(tmp_path, built):
    cfg0 = experiment.load("vsi-rl-fcs", ["delay=0"])
    cfg1 = experiment.load("vsi-rl-fcs", ["delay=1"])
    mds = experiment.prepare(cfg0)
    notes = osp.check_osp(cfg0, mds)
    assert any(re.search(r"ctrl has delay = 0 .* behaves as delay = 1 \(outputs from t_k \+ 0\.0001 s\)", n)
               for n in notes), notes
    assert not any("delay" in n for n in osp.check_osp(cfg1, experiment.prepare(cfg1)))
    # the delay has no place in an OSP file: both export to the same system
    a = osp.export_osp(cfg0, mds, tmp_path / "d0").read_text()
    b = osp.export_osp(cfg1, experiment.prepare(cfg1), tmp_path / "d1").read_text()
    assert a == b


def test_events_and_recording_are_notes(built):
    cfg = experiment.load("pmsm-torque-step")
    notes = osp.check_osp(cfg, experiment.prepare(cfg))
    assert any("1 event(s) (events[0]) are not part of an OSP file" in n for n in notes), notes
    assert any("[record], [metrics], [plots]" in n for n in notes), notes


def test_cli_export_osp(tmp_path, built, capsys):
    status = main(["export-osp", "vsi-rl-fcs", "-o", str(tmp_path / "x"), "--set", "Ts=300e-6"])
    cap = capsys.readouterr()
    assert status == 0
    assert cap.out.strip() == str(tmp_path / "x" / "OspSystemStructure.xml")
    assert "note: ctrl has delay = 0" in cap.err
    assert sorted(p.name for p in (tmp_path / "x").iterdir()) == [
        "OspSystemStructure.xml", "fcs_mpc.fmu", "vsi_rl.fmu"]
    text = (tmp_path / "x" / "OspSystemStructure.xml").read_text()
    assert '<Simulator name="ctrl" source="fcs_mpc.fmu" stepSize="0.0003">' in text
    assert '<InitialValue variable="two_step"><Boolean value="false"/></InitialValue>' in text
    assert main(["export-osp", "no-such-scenario", "-o", str(tmp_path / "y")]) == 2


def test_seconds_text_survives_libcosims_truncation():
    # libcosim truncates s * 1e9: 15 ns written as 1.5e-08 would come back as 14 ns
    assert int(1.5e-08 * 1e9) == 14
    for ns in (15, 30, 63, 12_500, 25_000, 100_000, 1_000_000, 1_012_500, 123_456_789):
        assert int(float(osp.seconds_text(ns)) * 1e9) == ns


# -- failures come back as clear errors --------------------------------------------------
@pytest.fixture(scope="module")
def small_osp(tmp_path_factory, built):
    cfg = experiment.load("vsi-rl-fcs-delay", ["stop_time=0.001"])
    return osp.export_osp(cfg, experiment.prepare(cfg), tmp_path_factory.mktemp("osp"))


def test_load_error_carries_libcosims_message(tmp_path, small_osp):
    bad = tmp_path / "OspSystemStructure.xml"
    bad.write_text(small_osp.read_text().replace('simulator="plant" name="ia"', 'simulator="plant" name="i_a"')
                   .replace('source="', f'source="{small_osp.parent}/'))
    with pytest.raises(CosimError, match=r"cannot load .*No such variable: plant:i_a"):
        run_libcosim(tmp_path, 0.001)


def test_init_crash_is_a_cosim_error(tmp_path, small_osp):
    # a non-physical parameter fails the FMU's initialisation: libcosim aborts (SIGABRT)
    text = small_osp.read_text().replace('<InitialValue variable="L"><Real value="0.01"/>',
                                         '<InitialValue variable="L"><Real value="-1.0"/>', 1)
    (tmp_path / "OspSystemStructure.xml").write_text(text.replace('source="', f'source="{small_osp.parent}/'))
    with pytest.raises(CosimError, match=r"killed by SIGABRT .*: plant: parameter L = -1.0 H is outside "
                                         r"the accepted range.*\n  its output:\n(.*\n)*.*cosim::error"):
        run_libcosim(tmp_path, 0.001)


def test_unknown_or_unobservable_variable_is_a_config_error(small_osp):
    with pytest.raises(ConfigError, match="instance 'plant' has no variable 'i_a'"):
        run_libcosim(small_osp.parent, 0.001, ["plant.i_a"])
    with pytest.raises(ConfigError, match="ctrl.two_step is Boolean: .*Real and Integer variables only"):
        run_libcosim(small_osp.parent, 0.001, ["ctrl.two_step"])


def test_every_base_step_is_kept(small_osp):
    """Past libcosimpy's 10 000-sample default buffer, and its trimming of the last sample;
    a slave at 4 base steps per step comes back whole."""
    r = run_libcosim(small_osp.parent, 0.3, ["plant.ia", "ctrl.Sa"])
    n = round(0.3 / 25e-6)
    assert len(r["time"]) == n + 1 > 10_000
    assert r["time"][-1] == pytest.approx(0.3, abs=1e-15)
    assert r.info["steps_s"] == pytest.approx({"plant": 25e-6, "ctrl": 100e-6})
    held = r["ctrl.Sa"][:-1].reshape(-1, 4)                              # t_k .. t_k + 3 h
    assert np.all(held == held[:, :1])
    assert np.count_nonzero(np.diff(r["plant.ia"][-4000:])) > 3000       # live to the end
