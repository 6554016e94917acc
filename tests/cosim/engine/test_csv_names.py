"""results.csv is CSV as RFC 4180 has it: an FMU output whose name holds a comma, a double
quote or a line break (FMI names may hold anything) is quoted in the header, so every row
has as many fields as the header and each name stays over its own column; ordinary names
are written as they always were (cosim.engine.recorder)."""
from __future__ import annotations

import csv
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from cosim import experiment
from cosim.engine.recorder import CsvRecorder, header_line, read_csv
from cosim.interop import compare

_TESTS = str(Path(__file__).resolve().parents[2])  # tests/, for native_fmu
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)
from native_fmu import MAP, build_native_fmu, have_compiler  # noqa: E402

ODD = ["p.x,y", 'p.say "hi"', "p.a\nb", "p.c\rd", "p.'q,r'"]


def csv_rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.reader(f))


def test_ordinary_names_are_written_as_they_are():
    assert header_line(["time", "plant.ia", "ctrl.S[1]", "der(x)", "p.'a b'"]) == \
        "time,plant.ia,ctrl.S[1],der(x),p.'a b'\n"


def test_odd_names_are_quoted_and_read_back_column_for_column(tmp_path):
    path = tmp_path / "results.csv"
    names = ["p.u"] + ODD + ["p.z"]
    rec = CsvRecorder(path, names, ["Real", "Integer"] + ["Real"] * (len(names) - 2))
    rows = [[k * 0.5] + [10 * k + j for j in range(len(names))] for k in range(5)]
    for r in rows:
        rec.write(r)
    rec.close()
    assert path.read_bytes().decode().startswith(
        'time,p.u,"p.x,y","p.say ""hi""","p.a\nb","p.c\rd","p.\'q,r\'",p.z\n')
    got = csv_rows(path)
    assert got[0] == ["time"] + names
    assert len(got) == 1 + len(rows) and all(len(r) == len(got[0]) for r in got)
    cols, data = read_csv(path)
    assert cols == ["time"] + names
    np.testing.assert_array_equal(data, np.array(rows, dtype=float))
    cols, data = read_csv(path, ["p.z", "p.a\nb", "p.x,y"], first=2)
    assert cols == ["time", "p.z", "p.a\nb", "p.x,y"]
    np.testing.assert_array_equal(data, np.array(rows, dtype=float)[2:, [0, 7, 4, 2]])
    assert read_csv(path, ["p.c\rd"])[1][:, 1].tolist() == [10 * k + 4 for k in range(5)]


def test_header_only_with_odd_names(tmp_path):
    path = tmp_path / "results.csv"
    CsvRecorder(path, ODD).close()
    cols, data = read_csv(path)
    assert cols == ["time"] + ODD and data.shape == (0, 1 + len(ODD))


def _renamed(fmu: Path, out: Path, renames: dict[str, str]) -> Path:
    """A copy of ``fmu`` with outputs renamed in its modelDescription.xml (XML-escaped)."""
    with zipfile.ZipFile(fmu) as z:
        members = {n: z.read(n) for n in z.namelist()}
    xml = members["modelDescription.xml"].decode()
    for old, new in renames.items():
        attr = new.replace("&", "&amp;").replace('"', "&quot;").replace("\n", "&#10;")
        assert xml.count(f'name="{old}"') == 1
        xml = xml.replace(f'name="{old}"', f'name="{attr}"')
    members["modelDescription.xml"] = xml.encode()
    with zipfile.ZipFile(out, "w") as z:
        for n, data in members.items():
            z.writestr(n, data)
    return out




@pytest.mark.skipif(not have_compiler(), reason="needs gcc and fmpy's FMI headers")
def test_an_fmu_output_named_with_a_comma_keeps_its_column(tmp_path, built):
    """The native plant in the FCS-MPC loop twice, as built and with ``load.i[1]`` renamed
    ``load.i[1],x`` (and ``load.i[2]`` given a quote and a line break): the same rows, each
    value under its own name."""
    plain = build_native_fmu("fmi2", tmp_path / "native")
    renames = {"load.i[1]": "load.i[1],x", "load.i[2]": 'load."i"\n[2]'}
    edited = _renamed(plain, tmp_path / "edited.fmu", renames)
    infos = {}
    for label, fmu, text in (("plain", plain, MAP),
                             ("edited", edited, MAP.replace('"load.i[1]"', '"load.i[1],x"')
                              .replace('"load.i[2]"', '"load.\\"i\\"\\n[2]"'))):
        (tmp_path / f"{label}.toml").write_text(text)
        pm = compare.load_map(tmp_path / f"{label}.toml")
        ours = experiment.load("vsi-rl-fcs", ["stop_time=0.02"])
        raw, _ = compare.their_config(ours.raw, pm, fmu, Path(ours.file).parent)
        raw["metrics"]["periods"] = 1           # figures over the one period run
        cfg = experiment.from_dict(raw, pm.file, [], base=tmp_path)
        cfg.record = None                       # every output, the renamed ones included
        infos[label] = experiment.run(cfg, tmp_path / label, plots=False)
        assert infos[label]["status"] == "ok"
    a, b = csv_rows(tmp_path / "plain" / "results.csv"), csv_rows(tmp_path / "edited" / "results.csv")
    assert len(b) > 10 and all(len(r) == len(b[0]) for r in b)
    names = {f"plant.{k}": f"plant.{v}" for k, v in renames.items()}
    assert b[0] == [names.get(c, c) for c in a[0]]     # each name where the old one was
    assert b[1:] == a[1:]                               # the same values under them
    i1 = b[0].index("plant.load.i[1],x")
    assert len({r[i1] for r in b[1:]}) > 10             # a current, not a constant column
    ca, da = read_csv(tmp_path / "plain" / "results.csv")
    cb, db = read_csv(tmp_path / "edited" / "results.csv")
    assert cb == b[0]
    np.testing.assert_array_equal(db, da)
    np.testing.assert_array_equal(db[:, cb.index("plant.load.i[1],x")], da[:, ca.index("plant.load.i[1]")])
    # the figures of the run read the renamed columns as well
    fa, fb = infos["plain"]["metrics"], infos["edited"]["metrics"]
    assert isinstance(fa["i1_A"], float) and fb["i1_A"] == fa["i1_A"] and fb["thd_h50_pct"] == fa["thd_h50_pct"]
