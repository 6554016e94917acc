"""Map files of ``cosim compare`` (cosim.interop.compare): two of our parameters mapped onto
one of theirs pass a value on only when they agree (in their units); different values are
a config error naming the map entry, both of our variables and both values."""
from __future__ import annotations

import copy
import sys
from pathlib import Path

import pytest

from cosim import experiment
from cosim.cli import main
from cosim.engine.errors import ConfigError
from cosim.engine.fmi import read_fmu
from cosim.interop import compare

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
import cli_output  # noqa: E402
from native_fmu import build_native_fmu, have_compiler  # noqa: E402
from small_disk import tmpfs  # noqa: E402

RAW = {"fmus": [{"name": "plant", "fmu": "/nowhere/pmsm.fmu", "start": {"Ld": 1e-3, "Lq": 2e-3, "R": 0.5}}]}


def pm_of(tmp_path, variables: str):
    p = tmp_path / "map.toml"
    p.write_text(f'instance = "plant"\n[variables]\n{variables}')
    return compare.load_map(p)


def their_start(tmp_path, variables, start, ours_md=None):
    raw = copy.deepcopy(RAW)
    raw["fmus"][0]["start"] = start
    pm = pm_of(tmp_path, variables)
    cfg, _ = compare.their_config(raw, pm, Path("/nowhere/theirs.fmu"), tmp_path, ours_md)
    return cfg["fmus"][0]["start"]


def test_different_values_onto_one_of_theirs_are_refused(tmp_path):
    with pytest.raises(ConfigError) as e:
        their_start(tmp_path, 'Ld = "Ls"\nLq = "Ls"\nR = "Rs"\n', {"Ld": 1e-3, "Lq": 2e-3, "R": 0.5})
    text = str(e.value)
    assert e.value.file == str(tmp_path / "map.toml") and e.value.key == "variables.Lq", text
    for w in ("plant.Ld = 0.001", "plant.Lq = 0.002", "their 'Ls'", "different values"):
        assert w in text, text
    assert "\n" not in text


def test_equal_values_are_passed_on(tmp_path):
    assert their_start(tmp_path, 'Ld = "Ls"\nLq = "Ls"\nR = "Rs"\n', {"Ld": 1e-3, "Lq": 1e-3, "R": 0.5}) == \
        {"Ls": 1e-3, "Rs": 0.5}
    # one of them given, the other without a value at all (no model description): nothing to compare
    assert their_start(tmp_path, 'Ld = "Ls"\nLq = "Ls"\n', {"Ld": 1e-3}) == {"Ls": 1e-3}


def test_values_are_compared_in_their_units(tmp_path):
    variables = 'Ld = "Ls"\nLq = { name = "Ls", factor = 1e-3 }\n'   # our Lq in mH
    assert their_start(tmp_path, variables, {"Ld": 2e-3, "Lq": 2.0}) == {"Ls": 2e-3}
    with pytest.raises(ConfigError, match=r"plant\.Ld = 0\.002 and plant\.Lq = 3\.0 .*in their units") as e:
        their_start(tmp_path, variables, {"Ld": 2e-3, "Lq": 3.0})
    assert e.value.key == "variables.Lq"


def test_a_default_of_our_fmu_counts(tmp_path, built):
    """Our R given, our L left at our FMU's start value (0.01 H), both onto their load.R."""
    md = read_fmu(built["vsi_rl"])
    variables = 'R = "load.R"\nL = "load.R"\n'
    assert their_start(tmp_path, variables, {"R": 0.01}, md) == {"load.R": 0.01}
    with pytest.raises(ConfigError) as e:
        their_start(tmp_path, variables, {"R": 10.0}, md)
    assert e.value.key == "variables.L"
    assert "plant.R = 10.0 and plant.L = 0.01 (our FMU's start value)" in str(e.value)


@pytest.mark.skipif(not have_compiler(), reason="needs gcc and fmpy's FMI headers")
def test_cosim_compare_refuses_it_in_one_line(tmp_path, built, capsys):
    """Through the command line: exit 2, one line naming the map file and entry, nothing run."""
    plant = build_native_fmu("fmi2", tmp_path / "native")
    map_path = tmp_path / "map.toml"
    map_path.write_text('instance = "plant"\n[variables]\nSa = "inverter.S[1]"\nSb = "inverter.S[2]"\n'
                        'Sc = "inverter.S[3]"\nia = "load.i[1]"\nib = "load.i[2]"\nic = "load.i[3]"\n'
                        'Vdc = "dc.V"\nR = "load.R"\nL = "load.R"\n')
    out = tmp_path / "cmp"
    status = main(["compare", "vsi-rl-fcs", "--plant", str(plant), "--map", str(map_path),
                   "--set", "stop_time=0.01", "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert status == 2 and len(err.splitlines()) == 1, err
    assert f"{map_path}: variables.L: " in err and "plant.R = 10.0 and plant.L = 0.01" in err, err
    assert not out.exists()
    # the same values pass on
    ours = experiment.load("vsi-rl-fcs", ["stop_time=0.01", "plant.L=10.0"])
    raw, _ = compare.their_config(ours.raw, compare.load_map(map_path), plant, Path(ours.file).parent,
                                  read_fmu(built["vsi_rl"]))
    assert raw["fmus"][0]["start"]["load.R"] == 10.0


# -- the map file as bad input, found before either run (issue 16) ---------------------------
from native_fmu import MAP  # noqa: E402


def one_line(capsys) -> str:
    return cli_output.one_line(capsys.readouterr().err)


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    if not have_compiler():
        pytest.skip("needs gcc and fmpy's FMI headers")
    return build_native_fmu("fmi2", tmp_path_factory.mktemp("native"))


@pytest.mark.parametrize("kind, words", [
    ("folder", "--map: is a folder; expected a map file"),
    ("binary", "--map: not UTF-8 text (byte 0x80 at offset 128)"),
])
def test_a_map_that_is_a_folder_or_not_text_is_bad_input(tmp_path, capsys, kind, words):
    map_path = tmp_path / "map.toml"
    if kind == "folder":
        map_path.mkdir()
    else:
        map_path.write_bytes(bytes(range(256)))
    out = tmp_path / "cmp"
    assert main(["compare", "vsi-rl-fcs", "--plant", str(tmp_path / "nowhere.fmu"), "--map", str(map_path),
                 "--out", str(out)]) == 2
    err = one_line(capsys)
    assert f"{map_path}: {words}" in err, err
    assert not out.exists()


@pytest.mark.parametrize("start, key, words", [
    ("label = 5", "start.label", "plant.label is a String: expected a string, got 5"),
    ('labelx = "a"', "start.labelx", "instance 'plant' has no variable 'labelx'"),
    ('"protection.I_max" = "high"', 'start."protection.I_max"', "is a Real: expected a number"),
])
def test_map_start_values_are_checked_before_either_run(tmp_path, capsys, built, native, start, key, words):
    map_path = tmp_path / "map.toml"
    map_path.write_text(MAP + f"[start]\n{start}\n")
    out = tmp_path / "cmp"
    assert main(["compare", "vsi-rl-fcs", "--plant", str(native), "--map", str(map_path),
                 "--set", "stop_time=0.02", "--out", str(out), "--no-plots"]) == 2
    err = one_line(capsys)
    assert f"{map_path}: {key}: " in err and words in err and "fmus[" not in err, err
    assert not out.exists()


def test_their_start_value_from_a_mapping_names_the_mapping(tmp_path):
    """A scenario start value carried onto theirs by ``variables.R`` is named so."""
    pm = pm_of(tmp_path, 'R = "load.R"\n')
    raw = {"fmus": [{"name": "plant", "start": {"load.R": 10.0}}]}
    ours = {"fmus": [{"name": "plant", "start": {"R": 10.0}}]}
    e = compare.map_error(ConfigError("load.R out of range", pm.file, "fmus[0].start.load.R"), pm, raw, ours)
    assert (e.file, e.key, str(e)) == (pm.file, "variables.R", f"{pm.file}: variables.R: load.R out of range")
    other = ConfigError("something else", pm.file, "fmus[0].step")
    assert compare.map_error(other, pm, raw, ours) is other


def test_causality_messages_use_the_right_article(tmp_path, native):
    pm = pm_of(tmp_path, 'R = "load.i[1]"\n')
    from fmus.builder import ensure_built
    with pytest.raises(ConfigError) as e:
        compare.check_entries(pm, read_fmu(ensure_built("vsi_rl")[0]), read_fmu(native), str(native))
    assert "our R is a parameter, their load.i[1] is an output" in str(e.value), str(e.value)




@pytest.mark.parametrize("options", ["ro,size=100k", "size=100k"])
def test_compare_on_a_read_only_or_full_out_is_one_line(tmp_path, capsys, built, native, options):
    """A read-only --out is refused at the folder; a full one while our run writes (0.1 s:
    no notice of a window longer than the run before it). Exit 1, one line naming the file."""
    with tmpfs(tmp_path / "disk", options) as disk:
        map_path = tmp_path / "map.toml"
        map_path.write_text(MAP)
        out = disk / "cmp"
        assert main(["compare", "vsi-rl-fcs", "--plant", str(native), "--map", str(map_path),
                     "--set", "stop_time=0.1", "--out", str(out), "--no-plots"]) == 1
        err = one_line(capsys)
        assert ("Read-only file system" if options.startswith("ro") else "No space left on device") in err, err
        assert str(out) in err and "environment fault" in err, err
