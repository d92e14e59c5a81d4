"""Firmware outside firmware/hal/ is freestanding: it compiles for the Cortex-M4 with
no OS, and includes no OS or MCU header (only firmware/hal/ may)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
FW = REPO / "firmware"
DIRS = ["core", "isotp", "joint_ctrl", "flight_ctrl", "robot_ctrl", "proto"]
CFLAGS = ["-mcpu=cortex-m4", "-mthumb", "-ffreestanding", "-std=c11", "-Wall", "-Wextra",
          "-Wconversion", "-Werror"]
INCLUDES = [FW, FW / "hal" / "include", *(FW / d for d in DIRS)]

_INCLUDE_RE = re.compile(r'^\s*#\s*include\s*[<"]([^>"]+)[>"]', re.M)
#: Headers an application may not include (OS, sockets, libc I/O and heap, MCU).
_FORBIDDEN = re.compile(
    r"^(sys/|linux/|arpa/|netinet/|net/|asm/|bits/"
    r"|unistd\.h$|pthread\.h$|stdio\.h$|stdlib\.h$|fcntl\.h$|signal\.h$|poll\.h$|time\.h$"
    r"|sched\.h$|semaphore\.h$|dlfcn\.h$|msgpack|hcan\.h$"
    r"|stm32|core_cm|cmsis|system_stm32)",
    re.I,
)


def c_sources() -> list[Path]:
    return sorted(p for d in DIRS for p in (FW / d).rglob("*.c"))


def forbidden_includes(root: Path) -> list[str]:
    """``file:line: <header>`` for each forbidden include under root outside root/hal/."""
    bad = []
    for p in sorted(root.rglob("*")):
        if p.suffix not in (".c", ".h") or "hal" in p.relative_to(root).parts[:1]:
            continue
        text = p.read_text(errors="replace")
        # Drop comments so a header named in prose does not count.
        text = re.sub(r"/\*.*?\*/", lambda m: "\n" * m.group(0).count("\n"), text, flags=re.S)
        text = re.sub(r"//[^\n]*", "", text)
        for m in _INCLUDE_RE.finditer(text):
            if _FORBIDDEN.match(m.group(1)):
                line = text.count("\n", 0, m.start()) + 1
                bad.append(f"{p.relative_to(root)}:{line}: <{m.group(1)}>")
    return bad


def test_no_os_or_mcu_headers_outside_hal():
    bad = forbidden_includes(FW)
    assert not bad, "OS/MCU headers outside firmware/hal/:\n" + "\n".join(bad)


def test_scanner_catches_forbidden(tmp_path):
    """The scanner itself: catches real includes, ignores comments and hal/."""
    (tmp_path / "app").mkdir()
    (tmp_path / "hal" / "sim").mkdir(parents=True)
    (tmp_path / "app" / "a.c").write_text(
        '#include <stdint.h>\n/* #include <stdio.h> */\n// #include <unistd.h>\n'
        '#include "x.h"\n  #  include <sys/socket.h>\n#include "stm32f4xx.h"\n')
    (tmp_path / "app" / "b.h").write_text("#include <pthread.h>\n")
    (tmp_path / "hal" / "sim" / "ok.c").write_text("#include <sys/socket.h>\n")
    assert forbidden_includes(tmp_path) == [
        "app/a.c:5: <sys/socket.h>", "app/a.c:6: <stm32f4xx.h>", "app/b.h:1: <pthread.h>"]


@pytest.mark.skipif(not shutil.which("arm-none-eabi-gcc"),
                    reason="arm-none-eabi-gcc missing: apt-get install gcc-arm-none-eabi")
@pytest.mark.parametrize("src", c_sources(), ids=lambda p: str(p.relative_to(FW)))
def test_compiles_freestanding_for_cortex_m4(src, tmp_path):
    argv = ["arm-none-eabi-gcc", *CFLAGS, *(f"-I{d}" for d in INCLUDES), "-c", str(src),
            "-o", str(tmp_path / "x.o")]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"{src.relative_to(REPO)}:\n{r.stderr}"


#: robot_ctrl's board has a single-precision FPU (STM32F407, Cortex-M4F): its
#: sources build hard-float, and must need neither double arithmetic (software
#: __aeabi_d* calls on this FPU) nor libm (the app writes its few functions).
FPU_CFLAGS = ["-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-fno-math-errno",
              "-fsingle-precision-constant", "-Wdouble-promotion", "-O2"]
_NO_FPU_CALL = re.compile(
    r"^(__aeabi_d\w+|__aeabi_[fi]2d|__aeabi_d2\w+"
    r"|(sqrt|sin|cos|tan|atan2?|asin|acos|exp|log|pow|floor|ceil|fabs|fmod)f?)$")


def _undefined(obj: Path) -> set[str]:
    nm = subprocess.run(["arm-none-eabi-nm", "-u", str(obj)], capture_output=True, text=True,
                        timeout=60)
    return {ln.split()[-1] for ln in nm.stdout.splitlines() if ln.strip()}


@pytest.mark.skipif(not shutil.which("arm-none-eabi-gcc"),
                    reason="arm-none-eabi-gcc missing: apt-get install gcc-arm-none-eabi")
@pytest.mark.parametrize("src", sorted((FW / "robot_ctrl").glob("*.c")), ids=lambda p: p.name)
def test_robot_ctrl_is_single_precision_without_libm(src, tmp_path):
    obj = tmp_path / "x.o"
    argv = ["arm-none-eabi-gcc", *CFLAGS, *FPU_CFLAGS, *(f"-I{d}" for d in INCLUDES), "-c",
            str(src), "-o", str(obj)]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"{src.relative_to(REPO)}:\n{r.stderr}"
    bad = sorted(u for u in _undefined(obj) if _NO_FPU_CALL.match(u))
    assert not bad, f"{src.name} calls {bad}: double arithmetic or libm on the single-precision FPU"


@pytest.mark.skipif(not shutil.which("arm-none-eabi-gcc"),
                    reason="arm-none-eabi-gcc missing: apt-get install gcc-arm-none-eabi")
def test_fpu_check_catches_double_and_libm(tmp_path):
    """The check itself: a double division and a sinf call are caught."""
    src = tmp_path / "d.c"
    src.write_text("#include <math.h>\ndouble f(double a, double b) { return a / b; }\n"
                   "float g(float x) { return sinf(x); }\n")
    obj = tmp_path / "d.o"
    r = subprocess.run(["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mthumb", *FPU_CFLAGS[:3], "-c",
                        str(src), "-o", str(obj)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert {u for u in _undefined(obj) if _NO_FPU_CALL.match(u)} >= {"__aeabi_ddiv", "sinf"}


def test_there_is_firmware_to_check():
    assert any(p.parent.name == "core" for p in c_sources()), "no firmware/core/*.c found"


def _module_graph(root: Path) -> dict[str, set[str]]:
    """Module (file stem) -> the other modules whose headers its .c/.h include."""
    graph: dict[str, set[str]] = {}
    for d in DIRS:
        for p in sorted((root / d).glob("*.[ch]")):
            text = re.sub(r"/\*.*?\*/", "", p.read_text(errors="replace"), flags=re.S)
            deps = {Path(h).stem for h in _INCLUDE_RE.findall(text) if h.endswith(".h")}
            graph.setdefault(p.stem, set()).update(deps - {p.stem})
    return graph


def _cycle(graph: dict[str, set[str]]) -> list[str]:
    """One include cycle (as a path), or []."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str]:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph.get(n, ())):
            if state.get(m) == 1:
                return stack[stack.index(m):] + [m]
            if m not in state and (found := visit(m)):
                return found
        stack.pop()
        state[n] = 2
        return []

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return []


def test_no_include_cycle_between_modules():
    """The firmware's module include graph is acyclic. With the prototype
    check below no two modules depend on each other (jc.c and jc_tmcl.c did,
    through a prototype written into both)."""
    cyc = _cycle(_module_graph(FW))
    assert not cyc, "include cycle: " + " -> ".join(cyc)


#: A file-scope function declaration that is not static (a prototype).
_PROTO_RE = re.compile(
    r"^(?!static\b|typedef\b|extern\b|#)[A-Za-z_][\w \t\*]*\b(\w+)\s*\([^;{]*\)\s*;", re.M)


def test_no_hand_written_prototypes_in_sources():
    """A .c file declares no non-static function at file scope: another
    module's function comes from that module's header, never from a
    prototype copied into the caller."""
    bad = []
    for p in c_sources():
        text = re.sub(r"/\*.*?\*/", "", p.read_text(errors="replace"), flags=re.S)
        text = re.sub(r"//[^\n]*", "", text)
        bad += [f"{p.relative_to(FW)}: {m.group(1)}" for m in _PROTO_RE.finditer(text)
                if p.parent.name != "proto"]
    assert not bad, "prototypes outside headers:\n" + "\n".join(bad)


def test_cycle_and_prototype_checks_catch_the_old_shape(tmp_path):
    """The checks themselves, on the shape the joint firmware had."""
    assert _cycle({"a": {"b"}, "b": {"a"}}) == ["a", "b", "a"]
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": set()}) == []
    src = "void jc_tmcl_send_cyclic(jc_t *self); /* jc_tmcl.c */\nstatic int f(void);\n"
    assert [m.group(1) for m in _PROTO_RE.finditer(src)] == ["jc_tmcl_send_cyclic"]
