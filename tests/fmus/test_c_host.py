"""Our FMUs in a C host that sets nothing (fmus/loader.py, issue 17), FMI 2.0 and FMI 3.0
builds: tests/fixtures/native/fmi2_host.c and fmi3_host.c load each binary with
dlopen(RTLD_LOCAL), the way C/C++ hosts do, in an empty environment: two instances of one
FMU and of two FMUs in one process, instantiate/free/instantiate again, and process exit
(no memory error under valgrind). Where the recorded Python is not there, instantiate fails
with a log naming it, not a segfault."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/, for native_fmu
from native_fmu import fmi_include_dir, have_compiler  # noqa: E402

from fmus import builder, loader  # noqa: E402

NATIVE = Path(__file__).resolve().parents[1] / "fixtures" / "native"

pytestmark = pytest.mark.skipif(not have_compiler() or loader.why_not() is not None,
                                reason=f"needs gcc and a shared libpython ({loader.why_not()})")

#: FMI version -> (host's NULL probe, the loader's message on a wrong resources location)
CALL_ON_NULL = {2: "fmi2SetupExperiment(NULL) -> 3", 3: "fmi3EnterInitializationMode(NULL) -> 3"}


@pytest.fixture(scope="module", params=[2, 3], ids=["fmi2", "fmi3"])
def fmi(request):
    return request.param


@pytest.fixture(scope="module")
def host(tmp_path_factory, fmi):
    exe = tmp_path_factory.mktemp("host") / f"fmi{fmi}_host"
    subprocess.run(["gcc", "-O1", "-std=c99", "-Wall", f"-I{fmi_include_dir()}", str(NATIVE / f"fmi{fmi}_host.c"),
                    "-ldl", "-o", str(exe)], check=True)
    return exe


@pytest.fixture(scope="module")
def fmus(fmi, fmu_dir, built):
    """The plant and controller of paper 002 as FMI ``fmi``.0 builds."""
    return {n: built[n] if fmi == 2 else builder.ensure_built(n, fmu_dir, 3)[0] for n in ("vsi_rl", "fcs_mpc")}


def unpacked(fmu: Path, dest: Path) -> list[str]:
    """``fmu`` extracted into ``dest``: [binary, resources, guid] for the host (FMI 2.0: the
    resources URI and the guid; FMI 3.0: the resources path and the instantiation token)."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    md = (dest / "modelDescription.xml").read_text()
    ident = re.search(r'<CoSimulation[^>]*modelIdentifier="([^"]+)"', md).group(1)
    if 'fmiVersion="3.0"' in md:
        token = re.search(r'instantiationToken="([^"]+)"', md).group(1)
        return [str(dest / "binaries" / loader.PLATFORMS[3] / f"{ident}.so"), f"{dest / 'resources'}/", token]
    guid = re.search(r'guid="([^"]+)"', md).group(1)
    return [str(dest / "binaries" / loader.PLATFORMS[2] / f"{ident}.so"), (dest / "resources").as_uri(), guid]


def run_host(host, args, env=None):
    # an empty environment: what a C host started from a clean shell without our settings has
    return subprocess.run([str(host), *args], capture_output=True, text=True, timeout=120,
                          env={"PATH": "/usr/bin:/bin", **(env or {})})


def test_two_fmus_two_instances_each_twice_in_one_c_host(tmp_path, fmus, host):
    plant = unpacked(fmus["vsi_rl"], tmp_path / "plant")
    ctrl = unpacked(fmus["fcs_mpc"], tmp_path / "ctrl")
    r = run_host(host, ["400", "2", *plant, *ctrl])
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [f"round {k}: 2 FMU(s) x 2 instance(s), 400 steps to t = 0.01 s"
                                     for k in (0, 1)] + [f"libpython: {loader.python_info()['libpython']}"]


DEBIAN = "/usr/lib/x86_64-linux-gnu/libpython3.11.so.1.0"


@pytest.mark.skipif(not Path(DEBIAN).is_file() or loader.python_info()["libpython"] == DEBIAN
                    or not loader.python_info()["version"].startswith("3.11."),
                    reason="needs Debian's Python 3.11 beside the 3.11 that builds")
def test_the_environment_points_an_fmu_at_another_python(tmp_path, fmus, host):
    """This machine's other Python (Debian's 3.11, no numpy of its own) runs the FMU built by
    the venv's, with its prefix and the venv's site-packages named."""
    plant = unpacked(fmus["vsi_rl"], tmp_path / "plant")
    r = run_host(host, ["10", "1", *plant], env={
        "FCSMPC_LIBPYTHON": DEBIAN, "FCSMPC_PYTHONHOME": "/usr",
        "FCSMPC_PYTHONPATH": loader.python_info()["path"]})
    assert r.returncode == 0, r.stderr[-2000:]
    assert [x for x in r.stdout.splitlines() if x.startswith("libpython")] == [f"libpython: {DEBIAN}"]


def test_without_the_recorded_python_instantiate_fails_and_says_why(tmp_path, fmus, host, fmi):
    plant = unpacked(fmus["vsi_rl"], tmp_path / "plant")
    r = run_host(host, ["10", "1", *plant], env={"FCSMPC_LIBPYTHON": "/nowhere/libpython3.so"})
    assert r.returncode == 5, (r.returncode, r.stderr)          # NULL from instantiate, no signal
    assert "cannot load the Python this FMU was built with (/nowhere/libpython3.so)" in r.stderr
    assert "FCSMPC_LIBPYTHON" in r.stderr
    assert CALL_ON_NULL[fmi] in r.stderr                         # fmiXError for a host going on


def test_a_wrong_resources_location_is_a_logged_null_and_later_calls_are_errors(tmp_path, fmus, host, fmi):
    """pythonfmu 0.7.0 (and pythonfmu3) segfault in instantiate when the resources folder is
    not there; the loader says so and returns NULL. The host then calls the next function on
    NULL, as Ecos 0.7.2 does: fmiXError (3), no signal."""
    binary, _, guid = unpacked(fmus["vsi_rl"], tmp_path / "plant")
    where = (tmp_path / "no where").as_uri() if fmi == 2 else f"{tmp_path / 'no where'}/"
    r = run_host(host, ["10", "1", binary, where, guid])
    assert r.returncode == 5, (r.returncode, r.stderr[-2000:])
    said = "fmuResourceLocation" if fmi == 2 else "resourcePath"
    assert f"{said} {where} is not this FMU's resources folder" in r.stderr
    assert CALL_ON_NULL[fmi] in r.stderr


@pytest.mark.parametrize("form", ["file:{}", "file://localhost{}", "percent-encoded"])
def test_resources_uri_forms_hosts_pass(tmp_path, fmus, host, fmi, form):
    """FMI 2.0: file:/p and file://localhost/p are file URIs too, and any character may be
    %-encoded (pythonfmu itself reads only file:///p with %20)."""
    if fmi == 3:
        pytest.skip("FMI 3.0 passes a path, not a URI")
    binary, _, guid = unpacked(fmus["vsi_rl"], tmp_path / "a plant+1")
    res = str(tmp_path / "a plant+1" / "resources")
    uri = ("file://" + res.replace(" ", "%20").replace("+", "%2B")
           if form == "percent-encoded" else form.format(res))
    r = run_host(host, ["10", "1", binary, uri, guid])
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_no_memory_error_in_a_c_host_up_to_process_exit(tmp_path, fmus, host):
    """pythonfmu 0.7.0's binary, still loaded at exit, assigns to its destroyed global
    PyState pointer (a use-after-free: one Ecos run in 20 aborted with 'corrupted
    double-linked list'); the loader finalises it first (python_loader.c)."""
    plant = unpacked(fmus["vsi_rl"], tmp_path / "plant")
    ctrl = unpacked(fmus["fcs_mpc"], tmp_path / "ctrl")
    log = tmp_path / "valgrind.txt"
    supp = NATIVE / "ld_so.supp"
    r = subprocess.run(["valgrind", "--error-exitcode=99", f"--suppressions={supp}", f"--log-file={log}",
                        str(host), "10", "1", *plant, *ctrl], capture_output=True, text=True, timeout=600,
                       env={"PATH": "/usr/bin:/bin"})
    text = log.read_text()
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:], text[-4000:])
    assert "ERROR SUMMARY: 0 errors" in text, text[-4000:]


def test_the_build_records_the_python_it_embeds(fmus, fmi):
    with zipfile.ZipFile(fmus["vsi_rl"]) as z:
        info = json.loads(z.read("resources/fcsmpc_build.json"))
        names = z.namelist()
    assert info["c_host_loader"] is True and info["python"] == loader.python_info()
    assert Path(info["python"]["libpython"]).is_file() and Path(info["python"]["home"]).is_dir()
    assert info["fmi"] == f"{fmi}.0"
    assert f"binaries/{loader.PLATFORMS[fmi]}/VsiRlPlant.pythonfmu.so" in names
