"""Every numeric library at one instruction set (ehil.cpu_dispatch): which switches a CPU gets, that
a user's own setting wins, and that the libraries of a process that imports ehil first run the
AVX2 kernels, torch's included."""

import json
import os
import subprocess
import sys

import pytest
from conftest import ROOT

from ehil import cpu_dispatch
from ehil.tracking import machine_tags

AVX2 = {"sse4_2", "avx", "avx2", "fma"}
SKX = AVX2 | {"avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"}


def test_an_avx2_cpu_gets_every_library_pinned_and_opencv_nothing_to_disable():
    pins = cpu_dispatch.pins_for(AVX2)
    assert pins == cpu_dispatch.PINS  # nothing above AVX2 for OpenCV to leave out (it warns of the others)


def test_an_avx512_cpu_has_opencv_leave_out_what_it_has_above_avx2():
    assert cpu_dispatch.pins_for(SKX)["OPENCV_CPU_DISABLE"] == "AVX512-SKX"
    both = cpu_dispatch.pins_for(SKX | {"avx512_vnni", "avx_vnni"})["OPENCV_CPU_DISABLE"]
    assert both.split(",") == ["AVX_VNNI", "AVX512-SKX", "AVX512-CLX"]


def test_a_cpu_without_avx2_and_fma_is_left_alone():
    assert cpu_dispatch.pins_for({"sse4_2", "avx"}) == {}
    assert cpu_dispatch.pins_for({"avx2"}) == {}
    env = {}
    state = cpu_dispatch.pin(env, {"sse4_2", "avx"}, loaded={})
    assert env == {} and state["dispatch"] == "native"


def test_a_users_own_setting_wins_and_native_leaves_every_library_its_choice():
    env = {"OPENCV_IPP": "sse42"}
    state = cpu_dispatch.pin(env, AVX2, loaded={})
    assert env["OPENCV_IPP"] == "sse42" and state["kept"] == {"OPENCV_IPP": "sse42"}
    assert env["OPENBLAS_CORETYPE"] == "Haswell" and "OPENCV_IPP" not in state["set"]
    env = {"OPENCV_IPP": "avx2"}  # inherited from the stage that spawned this worker: pinned, not the user's
    assert cpu_dispatch.pin(env, AVX2, loaded={})["kept"] == {}
    env = {cpu_dispatch.SWITCH: "native"}
    assert cpu_dispatch.pin(env, AVX2, loaded={})["dispatch"] == "native" and list(env) == [cpu_dispatch.SWITCH]


def test_libraries_imported_before_the_pins_are_named():
    state = cpu_dispatch.pin({}, AVX2, loaded={"numpy": object()})
    assert state["too_late"] == ["numpy"]


CHECK = """
import json, sys
import ehil
from ehil import cpu_dispatch
import cv2, numpy, torch
print(json.dumps({"ipp": cv2.ipp.getIppVersion(), "describe": cpu_dispatch.describe(),
                  "aten": torch.backends.cpu.get_cpu_capability()}))
"""


@pytest.mark.skipif(not {"avx2", "fma"} <= cpu_dispatch.cpu_flags(), reason="the pins are for x86-64 CPUs with AVX2")
def test_a_process_that_imports_ehil_first_runs_the_avx2_kernels():
    env = {k: v for k, v in os.environ.items() if k not in cpu_dispatch.PINS and k != "OPENCV_CPU_DISABLE"
           and k != cpu_dispatch.SWITCH}
    env["PYTHONPATH"] = str(ROOT / "src")
    res = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, env=env, timeout=120, check=False)
    assert res.returncode == 0, res.stderr[-2000:]
    got = json.loads(res.stdout)
    assert "AVX2" in got["ipp"] and got["describe"] == "avx2" and got["aten"] == "AVX2"
    assert "OPENCV:" not in res.stderr  # no feature named that this CPU lacks
    # a user's own choice reaches the library
    res = subprocess.run([sys.executable, "-c", CHECK], capture_output=True, text=True, timeout=120, check=False,
                         env={**env, "OPENCV_IPP": "sse42"})
    got = json.loads(res.stdout)
    assert "SSE4.2" in got["ipp"] and "OPENCV_IPP=sse42" in got["describe"]


def test_every_run_is_tagged_with_the_cpu_its_dispatch_and_the_libraries_versions():
    tags = machine_tags()
    assert set(tags) == {"ehil.cpu", "ehil.cpu_dispatch", "ehil.libraries"}
    assert "numpy==" in tags["ehil.libraries"] and "opencv-python-headless==" in tags["ehil.libraries"]
    assert tags["ehil.cpu"]


def test_constraints_pin_every_numeric_library_the_tags_name():
    pinned = {line.split("==")[0] for line in (ROOT / "constraints.txt").read_text().splitlines()
              if line and not line.startswith("#")}
    from ehil.tracking import NUMERIC_LIBRARIES
    assert set(NUMERIC_LIBRARIES) - {"torch"} <= pinned  # torch: pyproject.toml pins it
