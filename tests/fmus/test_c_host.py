"""Our FMUs in a C host that sets nothing (fmus/loader.py, issue 17): tests/fixtures/native/
fmi2_host.c loads each binary with dlopen(RTLD_LOCAL), the way C/C++ hosts do, in an empty
environment: two instances of one FMU and of two FMUs in one process, instantiate/free/
instantiate again, and process exit. Where the recorded Python is not there, fmi2Instantiate
fails with a log naming it, not a segfault."""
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

from fmus import loader  # noqa: E402

HOST_C = Path(__file__).resolve().parents[1] / "fixtures" / "native" / "fmi2_host.c"

pytestmark = pytest.mark.skipif(not have_compiler() or loader.why_not() is not None,
                                reason=f"needs gcc and a shared libpython ({loader.why_not()})")


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    exe = tmp_path_factory.mktemp("host") / "fmi2_host"
    subprocess.run(["gcc", "-O1", "-std=c99", "-Wall", f"-I{fmi_include_dir()}", str(HOST_C), "-ldl",
                    "-o", str(exe)], check=True)
    return exe


def unpacked(fmu: Path, dest: Path) -> list[str]:
    """``fmu`` extracted into ``dest``: [binary, resources URI, guid] for the host."""
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    md = (dest / "modelDescription.xml").read_text()
    ident = re.search(r'<CoSimulation[^>]*modelIdentifier="([^"]+)"', md).group(1)
    guid = re.search(r'guid="([^"]+)"', md).group(1)
    return [str(dest / "binaries" / loader.PLATFORM / f"{ident}.so"), (dest / "resources").as_uri(), guid]


def run_host(host, args, env=None):
    # an empty environment: what a C host started from a clean shell without our settings has
    return subprocess.run([str(host), *args], capture_output=True, text=True, timeout=120,
                          env={"PATH": "/usr/bin:/bin", **(env or {})})


def test_two_fmus_two_instances_each_twice_in_one_c_host(tmp_path, built, host):
    plant = unpacked(built["vsi_rl"], tmp_path / "plant")
    ctrl = unpacked(built["fcs_mpc"], tmp_path / "ctrl")
    r = run_host(host, ["400", "2", *plant, *ctrl])
    assert r.returncode == 0, r.stderr
    assert r.stdout.splitlines() == [f"round {k}: 2 FMU(s) x 2 instance(s), 400 steps to t = 0.01 s"
                                     for k in (0, 1)]


def test_without_the_recorded_python_instantiate_fails_and_says_why(tmp_path, built, host):
    plant = unpacked(built["vsi_rl"], tmp_path / "plant")
    r = run_host(host, ["10", "1", *plant], env={"FCSMPC_LIBPYTHON": "/nowhere/libpython3.so"})
    assert r.returncode == 5, (r.returncode, r.stderr)          # NULL from fmi2Instantiate, no signal
    assert "cannot load the Python this FMU was built with (/nowhere/libpython3.so)" in r.stderr
    assert "FCSMPC_LIBPYTHON" in r.stderr
    assert "fmi2SetupExperiment(NULL) -> 3" in r.stderr           # fmi2Error for a host going on


def test_a_wrong_resources_uri_is_a_logged_null_and_later_calls_are_errors(tmp_path, built, host):
    """pythonfmu 0.7.0 segfaults in fmi2Instantiate when the resources folder is not there;
    the loader says so and returns NULL. The host then calls fmi2SetupExperiment on NULL, as
    Ecos 0.7.2 does: fmi2Error (3), no signal."""
    binary, _, guid = unpacked(built["vsi_rl"], tmp_path / "plant")
    uri = (tmp_path / "no where").as_uri()
    r = run_host(host, ["10", "1", binary, uri, guid])
    assert r.returncode == 5, (r.returncode, r.stderr[-2000:])
    assert f"fmuResourceLocation {uri} is not this FMU's resources folder" in r.stderr
    assert "fmi2SetupExperiment(NULL) -> 3" in r.stderr


@pytest.mark.parametrize("form", ["file:{}", "file://localhost{}", "percent-encoded"])
def test_resources_uri_forms_hosts_pass(tmp_path, built, host, form):
    """file:/p and file://localhost/p are file URIs too, and any character may be %-encoded
    (pythonfmu itself reads only file:///p with %20)."""
    binary, _, guid = unpacked(built["vsi_rl"], tmp_path / "a plant+1")
    res = str(tmp_path / "a plant+1" / "resources")
    uri = ("file://" + res.replace(" ", "%20").replace("+", "%2B")
           if form == "percent-encoded" else form.format(res))
    r = run_host(host, ["10", "1", binary, uri, guid])
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:])


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="needs valgrind")
def test_no_memory_error_in_a_c_host_up_to_process_exit(tmp_path, built, host):
    """pythonfmu 0.7.0's binary, still loaded at exit, assigns to its destroyed global
    PyState pointer (a use-after-free: one Ecos run in 20 aborted with 'corrupted
    double-linked list'); the loader finalises it first (python_loader.c)."""
    plant = unpacked(built["vsi_rl"], tmp_path / "plant")
    ctrl = unpacked(built["fcs_mpc"], tmp_path / "ctrl")
    log = tmp_path / "valgrind.txt"
    supp = HOST_C.with_name("ld_so.supp")
    r = subprocess.run(["valgrind", "--error-exitcode=99", f"--suppressions={supp}", f"--log-file={log}",
                        str(host), "10", "1", *plant, *ctrl], capture_output=True, text=True, timeout=600,
                       env={"PATH": "/usr/bin:/bin"})
    text = log.read_text()
    assert r.returncode == 0, (r.returncode, r.stderr[-2000:], text[-4000:])
    assert "ERROR SUMMARY: 0 errors" in text, text[-4000:]


def test_the_build_records_the_python_it_embeds(built):
    with zipfile.ZipFile(built["vsi_rl"]) as z:
        info = json.loads(z.read("resources/fcsmpc_build.json"))
        names = z.namelist()
    assert info["c_host_loader"] is True and info["python"] == loader.python_info()
    assert Path(info["python"]["libpython"]).is_file() and Path(info["python"]["home"]).is_dir()
    assert any(n.endswith(".pythonfmu.so") for n in names)
