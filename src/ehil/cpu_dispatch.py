"""One instruction set for numpy, OpenBLAS, OpenCV and torch, so that `dvc repro` gives the same bytes on
any x86-64 machine with AVX2 and FMA (issue 12: the same trials must give the same figures).

numpy, OpenCV (its own kernels and Intel IPP's), OpenBLAS, MKL, oneDNN and ATen each choose their
kernels by the CPU they find, and kernels for different instruction sets round differently. Seen
here, with each library's switch: OpenCV's ``addWeighted`` (the world's renderer blends with it)
gives other pixels without AVX2, its bilinear ``resize`` (the renderer's texture) others on IPP's
SSE4.2 kernels than on its AVX2 ones, ``warpAffine`` others without IPP; a machine with AVX-512
picks AVX-512 kernels in all of these libraries. A run of every stage from scratch on an AMD EPYC
(AVX2, no AVX-512) wrote other episode videos than the committed run had, on a machine and with
library versions nobody recorded, and trained another F1 from them: hence these switches, the
versions in ``constraints.txt``, and both in every MLflow run's tags (``ehil.tracking``).

``pin()`` sets the switches of numpy, OpenBLAS, OpenCV and torch (ATen, oneDNN, MKL) to AVX2 (where
the user has not set them), before they are imported: ``ehil/__init__.py`` calls it, so a stage's
process and every worker it spawns (they inherit the environment) run their AVX2 kernels. On a
machine whose best is AVX2 they change nothing (checked on that EPYC: episodes recorded again, and
F1 retrained, the same bytes as without numpy's, OpenBLAS's and OpenCV's switches); on one with
AVX-512 they give up its wider kernels. On an AMD EPYC with AVX-512 (2026-12-19) the data stages
came out as the committed run's with those three alone, and F1 came out another network; with
torch's three switches too, F1 trained to the committed bytes (of the three, oneDNN's moved F1; with
ATen's or MKL's left out, F1 and F3 were the same bytes). Not covered: ONNX Runtime's MLAS
kernels, which have no switch (the closed loop's networks run in it), and the thread count (2
here), which splits reductions. ``EHIL_CPU_DISPATCH=native`` leaves every library to choose.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

# Set to "native" to leave every library its own choice (faster on AVX-512, other low bits).
SWITCH = "EHIL_CPU_DISPATCH"
# Each library's switch, at AVX2 (their documented environment variables).
PINS = {
    "OPENBLAS_CORETYPE": "Haswell",  # numpy's matrix products (OpenBLAS's AVX2 kernels)
    "NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR",  # numpy's dispatch above AVX2
    "OPENCV_IPP": "avx2",  # the IPP kernels inside OpenCV
    # torch's: ATen's vectorised kernels, oneDNN's convolutions, MKL's matrix products. MKL's is
    # MKL_ENABLE_INSTRUCTIONS (the highest instruction set it may dispatch to), not MKL_CBWR: CBWR
    # also fixes MKL's code path on any CPU, and with it (and the other two) the AVX2 EPYC trained
    # another F3 than without them, so it is not a no-op on an AVX2 machine.
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
}
# OpenCV's dispatched targets above AVX2 (its build's list) and the CPU flags each needs: a target
# is named in OPENCV_CPU_DISABLE only where the CPU has it (OpenCV warns about the others).
OPENCV_ABOVE_AVX2 = {
    "AVX_VNNI": ("avx_vnni",),
    "AVX512-SKX": ("avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl"),
    "AVX512-CLX": ("avx512f", "avx512cd", "avx512bw", "avx512dq", "avx512vl", "avx512_vnni"),
}
LIBRARIES = ("numpy", "cv2", "torch")  # the ones that read their switch when first imported

_state: dict = {}


def cpu_flags() -> set[str]:
    """The CPU's feature flags (Linux's /proc/cpuinfo); empty where there is none."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def pins_for(flags: set[str]) -> dict[str, str]:
    """The switches for a CPU with ``flags``: none below AVX2 with FMA (nothing to pin to)."""
    if not {"avx2", "fma"} <= flags:
        return {}
    pins = dict(PINS)
    above = [name for name, need in OPENCV_ABOVE_AVX2.items() if set(need) <= flags]
    if above:
        pins["OPENCV_CPU_DISABLE"] = ",".join(above)
    return pins


def pin(environ=None, flags: set[str] | None = None, loaded=None) -> dict:
    """Set the switches in ``environ`` (default: this process's) where they are unset, and say what
    holds: ``set`` (what this call set), ``kept`` (a user's own other values, which win), ``too_late``
    (libraries imported before the call, which read their switch already)."""
    environ = os.environ if environ is None else environ
    loaded = sys.modules if loaded is None else loaded
    if environ.get(SWITCH, "").lower() == "native":
        state = {"dispatch": "native", "set": {}, "kept": {}, "too_late": []}
    else:
        if flags is None:
            flags = cpu_flags() if platform.machine() in ("x86_64", "AMD64") else set()
        pins = pins_for(flags)
        state = {"dispatch": "avx2" if pins else "native", "set": {}, "kept": {},
                 "too_late": [name for name in LIBRARIES if name in loaded] if pins else []}
        for name, value in pins.items():
            if name in environ:  # a worker inherits its stage's pins: those are no choice of the user's
                if environ[name] != value:
                    state["kept"][name] = environ[name]
            else:
                environ[name] = value
                state["set"][name] = value
    if environ is os.environ:
        _state.clear()
        _state.update(state)
    return state


def describe() -> str:
    """One line for a run's tags: the dispatch this process runs and why."""
    if not _state:
        return "native"
    text = _state["dispatch"]
    if _state["kept"]:
        text += "; the user's own " + ", ".join(f"{k}={v}" for k, v in sorted(_state["kept"].items()))
    if _state["too_late"]:
        text += "; not pinned (imported first): " + ", ".join(_state["too_late"])
    return text
