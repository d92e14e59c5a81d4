"""The STM32F4 board build (issue 8): ``make firmware`` images, flash and RAM
budgets, the same application and core sources as the sim build, no platform
``#if`` in application code, and bit-exact golden vectors under
qemu-system-arm against the host build of the same vector driver.

Build directories: ``HIL_ARM_BUILD`` (default ``build/arm``, what ``make
firmware`` uses) and ``HIL_BUILD_DIR`` (default ``build``, the host build of
``make build``). Both are (re)built here under a file lock, so parallel
pytest workers do not build the same tree at once.
"""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import socket
import subprocess
from collections.abc import Iterator
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
ARM_BUILD = Path(os.environ.get("HIL_ARM_BUILD", REPO / "build" / "arm"))
HOST_BUILD = Path(os.environ.get("HIL_BUILD_DIR") or REPO / "build")
TOOLCHAIN = REPO / "cmake" / "arm-none-eabi.cmake"
APP_DIRS = ("firmware/core/", "firmware/isotp/", "firmware/joint_ctrl/", "firmware/flight_ctrl/",
            "firmware/robot_ctrl/", "firmware/proto/")
KIB = 1024

#: Stated budgets (docs/board.md): flash = vectors + code + constants + .data
#: image; SRAM = .data + .bss + the 4 KiB main stack; CCM = .ccmbss.
BUDGETS = {
    "joint_ctrl": {"flash": 64 * KIB, "sram": 16 * KIB, "ccm": 8 * KIB},
    # the processor-in-the-loop joint image (board model inside, soft double)
    "joint_ctrl_pil": {"flash": 64 * KIB, "sram": 16 * KIB, "ccm": 8 * KIB},
    "flight_ctrl": {"flash": 64 * KIB, "sram": 16 * KIB, "ccm": 8 * KIB},
    # the cell controller holds a whole mission: 4 KiB of RCL text, 32 solved commands
    "robot_ctrl": {"flash": 64 * KIB, "sram": 32 * KIB, "ccm": 8 * KIB},
}
#: Sim executable (host build, bin/) for each board image.
SIM_EXE = {"joint_ctrl": "bin/joint_ctrl", "joint_ctrl_pil": "bin/joint_ctrl",
           "flight_ctrl": "bin/flight_ctrl", "robot_ctrl": "bin/robot_ctrl"}
FLASH_SECTIONS = {".isr_vector", ".text", ".ARM.exidx", ".preinit_array", ".init_array",
                  ".fini_array", ".data"}
SRAM_SECTIONS = {".data", ".bss", ".stack"}
#: Macros that name a platform; application code must not branch on them.
PLATFORM_MACRO = re.compile(
    r"\b(__arm__|__ARM_ARCH\w*|__thumb\w*|__ARM_EABI__|__linux__|__unix__|__x86_64__|__i386__"
    r"|__aarch64__|_WIN32|__APPLE__|__ELF__|STM32\w*|HIL_TARGET|HIL_BOARD\w*|HIL_SIM\w*"
    r"|BOARD_\w+|SIM_HAL\w*|__GLIBC__|__NEWLIB__)\b")
QEMU_TIMEOUT_S = 120
BUILD_TIMEOUT_S = 600

needs_arm = pytest.mark.skipif(
    shutil.which("arm-none-eabi-gcc") is None or shutil.which("qemu-system-arm") is None,
    reason="arm-none-eabi-gcc / qemu-system-arm not installed (tools/bootstrap.sh)")


def _run(cmd: list[str], timeout: float = BUILD_TIMEOUT_S) -> str:
    """Run a command; on failure show its output in the assertion."""
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, cwd=REPO)
    assert p.returncode == 0, (f"{' '.join(map(str, cmd))} failed ({p.returncode}):\n"
                               f"{p.stdout[-4000:]}\n{p.stderr[-4000:]}")
    return p.stdout + p.stderr


class _Lock:
    """An exclusive flock on ``path`` for the lifetime of the ``with`` block."""

    def __init__(self, path: Path) -> None:
        self.path = path

    def __enter__(self) -> _Lock:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.fd = os.open(self.path, os.O_CREAT | os.O_RDWR, 0o644)
        fcntl.flock(self.fd, fcntl.LOCK_EX)
        return self

    def __exit__(self, *exc: object) -> None:
        fcntl.flock(self.fd, fcntl.LOCK_UN)
        os.close(self.fd)


@pytest.fixture(scope="module")
def arm_build() -> Iterator[Path]:
    """Configure and build the board tree (what ``make firmware`` does)."""
    with _Lock(ARM_BUILD.parent / f".{ARM_BUILD.name}.lock"):
        _run(["cmake", "-S", str(REPO), "-B", str(ARM_BUILD), "-G", "Ninja",
              f"-DCMAKE_TOOLCHAIN_FILE={TOOLCHAIN}"])
        _run(["cmake", "--build", str(ARM_BUILD)])
    yield ARM_BUILD


@pytest.fixture(scope="module")
def host_build() -> Iterator[Path]:
    """The host build: its ninja graph (the sim executables' sources) and the
    host vector runner."""
    with _Lock(HOST_BUILD.parent / f".{HOST_BUILD.name}.lock"):
        if not (HOST_BUILD / "build.ninja").exists():
            _run(["cmake", "-S", str(REPO), "-B", str(HOST_BUILD), "-G", "Ninja"])
        _run(["cmake", "--build", str(HOST_BUILD), "-j2", "--target", "board_vectors"])
    yield HOST_BUILD


def section_sizes(elf: Path) -> dict[str, int]:
    """``arm-none-eabi-size -A`` as {section: bytes}."""
    out = _run(["arm-none-eabi-size", "-A", "-d", str(elf)])
    sizes = {}
    for line in out.splitlines():
        m = re.match(r"^(\.\S+)\s+(\d+)\s+(\d+)", line)
        if m:
            sizes[m.group(1)] = int(m.group(2))
    return sizes


def memory_use(sizes: dict[str, int]) -> dict[str, int]:
    return {
        "flash": sum(v for k, v in sizes.items() if k in FLASH_SECTIONS),
        "sram": sum(v for k, v in sizes.items() if k in SRAM_SECTIONS),
        "ccm": sizes.get(".ccmbss", 0),
    }


def compiled_sources(build: Path, target: str) -> set[str]:
    """Application/core sources compiled for ``target`` (ninja's command
    list of the target and everything it depends on)."""
    out = _run(["ninja", "-C", str(build), "-t", "commands", target])
    srcs = set()
    for m in re.finditer(r"\s-c\s+(\S+\.c)\b", out):
        p = Path(m.group(1))
        rel = (p if p.is_absolute() else (build / p)).resolve().relative_to(REPO).as_posix()
        if rel.startswith(APP_DIRS):
            srcs.add(rel)
    return srcs


def compile_flags(build: Path, target: str) -> dict[str, str]:
    """{application source: its compile command} for ``target``."""
    out = _run(["ninja", "-C", str(build), "-t", "commands", target])
    flags = {}
    for line in out.splitlines():
        m = re.search(r"\s-c\s+(\S+\.c)\b", line)
        if m:
            rel = Path(m.group(1)).resolve().relative_to(REPO).as_posix()
            if rel.startswith(APP_DIRS):
                flags[rel] = line
    return flags


def platform_conditionals(root: Path, dirs: tuple[str, ...]) -> list[str]:
    """``file:line: text`` of each #if/#ifdef/#ifndef/#elif on a platform macro."""
    bad = []
    for d in dirs:
        for p in sorted((root / d).rglob("*")):
            if p.suffix not in (".c", ".h", ".inc"):
                continue
            for n, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
                directive = re.match(r"^\s*#\s*(if|ifdef|ifndef|elif)\b", line)
                if directive and PLATFORM_MACRO.search(line):
                    bad.append(f"{p.relative_to(root)}:{n}: {line.strip()}")
    return bad


# ---------------------------------------------------------------- images

@needs_arm
@pytest.mark.parametrize("name", sorted(BUDGETS))
def test_images_and_reports(arm_build: Path, name: str) -> None:
    """make firmware: .elf/.bin/.hex per app, size and stack-usage reports."""
    elf, binf, hexf = (arm_build / f"{name}.{ext}" for ext in ("elf", "bin", "hex"))
    for f in (elf, binf, hexf):
        assert f.is_file() and f.stat().st_size > 0, f"missing {f}"
    head = elf.read_bytes()[:20]
    assert head[:4] == b"\x7fELF" and head[18] == 40, "not an ARM ELF"  # e_machine EM_ARM
    # The .bin starts with the vector table: initial SP in SRAM, reset in flash, Thumb.
    raw = binf.read_bytes()
    sp, reset = int.from_bytes(raw[0:4], "little"), int.from_bytes(raw[4:8], "little")
    assert 0x20000000 < sp <= 0x20020000, hex(sp)
    assert 0x0800C000 <= reset < 0x08100000 and reset & 1, hex(reset)
    # The parameter sectors (0x08004000..0x0800BFFF) are blank in the .bin.
    assert raw[0x4000:0xC000] == b"\xff" * 0x8000
    assert hexf.read_text().rstrip().endswith(":00000001FF")
    size_report = (arm_build / "size_report.txt").read_text()
    assert f"{name}.elf" in size_report and ".text" in size_report
    stack = (arm_build / "stack_usage.txt").read_text()
    targets = {"joint_ctrl": "jc_app", "joint_ctrl_pil": "jc_app", "flight_ctrl": "flight_ctrl",
               "robot_ctrl": "robot_ctrl"}
    assert re.search(rf"^\s*\d+\s+\w+\s+{targets[name]}\s", stack, re.M), \
        "app missing in stack report"


@needs_arm
@pytest.mark.parametrize("name", sorted(BUDGETS))
def test_budgets(arm_build: Path, name: str) -> None:
    """Flash and RAM within the stated budgets; stack frames bounded."""
    use = memory_use(section_sizes(arm_build / f"{name}.elf"))
    budget = BUDGETS[name]
    print(f"{name}: flash {use['flash']} B / {budget['flash']}, SRAM {use['sram']} B / "
          f"{budget['sram']}, CCM {use['ccm']} B / {budget['ccm']}")
    for k in ("flash", "sram", "ccm"):
        assert use[k] <= budget[k], f"{name}: {k} {use[k]} B over budget {budget[k]} B"
    assert use["flash"] > 4 * KIB, "image suspiciously small: app not linked?"


@needs_arm
def test_stack_frames_bounded(arm_build: Path) -> None:
    """No unbounded (dynamic) frame in firmware code; the largest frame fits
    well inside the 4 KiB main stack."""
    rows = []
    for line in (arm_build / "stack_usage.txt").read_text().splitlines()[1:]:
        parts = line.split()
        if len(parts) >= 4:
            rows.append((int(parts[0]), parts[1], parts[2], parts[3]))
    assert rows, "empty stack report"
    firmware = [r for r in rows if "tests/board/qemu" not in r[3]]
    dynamic = [r for r in firmware if r[1] != "static"]
    assert not dynamic, f"dynamic stack frames: {dynamic}"
    biggest = max(firmware)
    assert biggest[0] <= 3 * KIB, f"largest frame {biggest}"


@needs_arm
@pytest.mark.parametrize("name", sorted(BUDGETS))
def test_worst_case_stack(arm_build: Path, name: str) -> None:
    """Call-graph worst case (thread + deepest interrupt + FPU exception
    frame, stack_worst.txt) fits the main stack, with no recursion."""
    text = (arm_build / "stack_worst.txt").read_text()
    m = re.search(rf"^image {name} worst_bytes (-?\d+) stack_bytes (\d+) thread (\d+) isr (\d+)"
                  rf" exc_frame (\d+)(.*)$", text, re.M)
    assert m, f"no worst-case line for {name}"
    worst, stack, thread = int(m.group(1)), int(m.group(2)), int(m.group(3))
    print(f"{name}: worst-case stack {worst} B of {stack} B")
    assert "UNBOUNDED" not in m.group(6), f"{name}: recursion in the call graph"
    assert thread > 200, "thread path implausibly shallow: call graph incomplete?"
    assert worst <= stack, f"{name}: worst case {worst} B exceeds the {stack} B stack"


def test_stack_report_analysis(tmp_path: Path) -> None:
    """stack_report.py on a synthetic call graph: deepest path, library
    guess, an op behind an indirect call, an interrupt on top, recursion."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        "stack_report", REPO / "firmware" / "hal" / "stm32f4" / "stack_report.py")
    sr = importlib.util.module_from_spec(spec)
    assert spec.loader is not None
    spec.loader.exec_module(sr)
    obj = tmp_path / "CMakeFiles" / "t.dir"
    obj.mkdir(parents=True)

    def node(name: str, size: int, where: str = "a.c:1:1") -> str:
        return f'node: {{ title: "{name}" label: "{name}\\n{where}\\n{size} bytes (static)" }}\n'

    def edge(a: str, b: str) -> str:
        return f'edge: {{ sourcename: "{a}" targetname: "{b}" label: "x" }}\n'

    (obj / "main.c.ci").write_text(
        "graph: {\n" + node("Reset_Handler", 8) + node("main", 100) + node("app_step", 40)
        + node("op_send", 16, "main_x.c:1:1") + node("SysTick_Handler", 24)
        + edge("Reset_Handler", "main") + edge("main", "app_step")
        + edge("app_step", "__indirect_call") + edge("op_send", "memcpy") + "}\n")
    (tmp_path / "img.map").write_text("LOAD CMakeFiles/t.dir/main.c.obj\n")
    (tmp_path / "img.elf").write_bytes(b"")
    out = tmp_path / "worst.txt"
    assert sr.main(["x", str(tmp_path), str(out), "4096", str(tmp_path / "img.elf")]) == 0
    text = out.read_text()
    # 8 + 100 + 40 + 16 + memcpy 16 = 180; + SysTick 24 + FPU frame 104
    assert "image img worst_bytes 308 stack_bytes 4096 thread 180 isr 24 exc_frame 104" in text
    assert "op_send" in text and "memcpy (lib, 16)" in text
    (obj / "main.c.ci").write_text(
        "graph: {\n" + node("Reset_Handler", 8) + node("main", 100) + node("f", 10)
        + edge("Reset_Handler", "main") + edge("main", "f") + edge("f", "main") + "}\n")
    assert sr.main(["x", str(tmp_path), str(out), "4096", str(tmp_path / "img.elf")]) == 0
    assert "UNBOUNDED" in out.read_text()


@needs_arm
def test_werror_on_app_sources(arm_build: Path) -> None:
    """The board build compiles every application/core source with -Werror
    (proto: generated, -Werror without -Wconversion)."""
    for exe in ("joint_ctrl.elf", "joint_ctrl_pil.elf", "flight_ctrl.elf", "robot_ctrl.elf"):
        flags = compile_flags(arm_build, exe)
        assert flags, f"no application sources in {exe}"
        for src, cmd in flags.items():
            assert "-Werror" in cmd, f"{src} compiled without -Werror"
            assert "arm-none-eabi-gcc" in cmd and "-mcpu=cortex-m4" in cmd, src


# ---------------------------------------------------------------- same sources

@needs_arm
@pytest.mark.parametrize("name", sorted(BUDGETS))
def test_same_sources_as_sim(arm_build: Path, host_build: Path, name: str) -> None:
    """The board image compiles exactly the app/core sources the sim
    executable compiles."""
    sim = compiled_sources(host_build, SIM_EXE[name])
    board = compiled_sources(arm_build, f"{name}.elf")
    assert sim, f"no app sources found for sim {SIM_EXE[name]}"
    assert board == sim, f"board-only: {sorted(board - sim)}; sim-only: {sorted(sim - board)}"


@needs_arm
def test_same_macros_as_sim(arm_build: Path, host_build: Path) -> None:
    """Each application source sees the same -D macros on the board as in the
    sim build: no fork through the command line either."""
    def defines(cmd: str) -> set[str]:
        return set(re.findall(r"\s-D(\S+)", cmd))
    for name, exe in SIM_EXE.items():
        sim = compile_flags(host_build, exe)
        board = compile_flags(arm_build, f"{name}.elf")
        assert set(sim) == set(board) and sim, f"{name}: no common application sources"
        for src in sorted(set(sim) & set(board)):
            assert defines(board[src]) == defines(sim[src]), (
                f"{src}: board -D {sorted(defines(board[src]))} vs sim {sorted(defines(sim[src]))}")


def test_no_platform_ifdefs_in_app_code() -> None:
    bad = platform_conditionals(
        REPO, ("firmware/core", "firmware/isotp", "firmware/joint_ctrl", "firmware/flight_ctrl",
               "firmware/robot_ctrl"))
    assert not bad, "platform conditionals in application code:\n" + "\n".join(bad)


def test_platform_scanner_catches(tmp_path: Path) -> None:
    """The scanner itself: flags platform branches, ignores guards and others."""
    d = tmp_path / "firmware" / "core"
    d.mkdir(parents=True)
    (d / "a.h").write_text("#ifndef A_H\n#define A_H\n#if FX_DEBUG\n#endif\n#endif\n")
    (d / "b.c").write_text("#include \"a.h\"\n#ifdef __arm__\nint x;\n#endif\n"
                           "  # if defined(STM32F407xx) || 0\n#endif\n#elif __linux__\n")
    bad = platform_conditionals(tmp_path, ("firmware/core",))
    assert [b.split(":")[1] for b in bad] == ["2", "5", "7"], bad


# ---------------------------------------------------------------- bit-exactness

@needs_arm
def test_golden_vectors_bit_exact(arm_build: Path, host_build: Path, tmp_path: Path) -> None:
    """Core and application step functions: qemu (Cortex-M4, semihosting)
    output identical byte for byte to the host build of the same driver."""
    host = subprocess.run([str(host_build / "bin" / "board_vectors")], capture_output=True,
                          timeout=60, check=True).stdout
    out = tmp_path / "qemu.txt"
    p = subprocess.run(
        ["qemu-system-arm", "-M", "netduinoplus2", "-nographic", "-monitor", "none",
         "-serial", "none", "-chardev", f"file,id=sh0,path={out}",
         "-semihosting-config", "enable=on,target=native,chardev=sh0",
         "-kernel", str(arm_build / "board_vectors.elf")],
        capture_output=True, timeout=QEMU_TIMEOUT_S)
    err = p.stderr.decode(errors="replace")[-2000:]
    assert p.returncode == 0, f"qemu exit {p.returncode}: {err}"
    board = out.read_bytes()
    lines = host.decode().splitlines()
    # The run covered every suite and finished.
    for suite in ("fx", "pid", "ramp", "disder", "i2t", "crc", "jc-step", "jc", "fc-step", "fc"):
        assert any(ln.split(" ", 1)[0] == suite for ln in lines), f"suite {suite} missing"
    assert lines[-1].startswith("end "), lines[-1]
    assert int(lines[-1].split()[1], 16) == len(lines) - 1
    if board != host:
        blines = board.decode(errors="replace").splitlines()
        pairs = enumerate(zip(lines, blines, strict=False))
        diff = next((i for i, (a, b) in pairs if a != b), min(len(lines), len(blines)))
        pytest.fail(f"board output differs from host at line {diff + 1}:\n host:  "
                    f"{lines[diff] if diff < len(lines) else '<eof>'}\n board: "
                    f"{blines[diff] if diff < len(blines) else '<eof>'}")


# ---------------------------------------------------------------- real images boot

class GdbRemote:
    """Just enough of the GDB remote protocol to drive qemu's gdbstub:
    breakpoints, continue, step, registers (ARM: r0..r15 first)."""

    def __init__(self, sock: socket.socket, timeout_s: float = 30.0) -> None:
        self.sock = sock
        self.sock.settimeout(timeout_s)
        self.buf = b""

    def close(self) -> None:
        self.sock.close()

    def _byte(self) -> bytes:
        if not self.buf:
            data = self.sock.recv(4096)
            if not data:
                raise EOFError("gdbstub closed")
            self.buf = data
        b, self.buf = self.buf[:1], self.buf[1:]
        return b

    def cmd(self, data: str) -> str:
        pkt = f"${data}#{sum(data.encode()) & 0xFF:02x}".encode()
        self.sock.sendall(pkt)
        while (c := self._byte()) != b"+":
            if c == b"-":
                self.sock.sendall(pkt)
        while self._byte() != b"$":
            pass
        out = bytearray()
        while (c := self._byte()) != b"#":
            out += c
        self._byte()
        self._byte()
        self.sock.sendall(b"+")
        res, i = bytearray(), 0
        while i < len(out):  # run-length encoding: X*n
            if out[i:i + 1] == b"*" and res:
                res += res[-1:] * (out[i + 1] - 29)
                i += 2
            else:
                res += out[i:i + 1]
                i += 1
        return res.decode()

    def regs(self) -> list[int]:
        g = self.cmd("g")
        return [int.from_bytes(bytes.fromhex(g[8 * i:8 * i + 8]), "little") for i in range(16)]


def symbol(elf: Path, name: str) -> int:
    out = _run(["arm-none-eabi-nm", str(elf)])
    m = re.search(rf"^([0-9a-f]+) [TtW] {re.escape(name)}$", out, re.M)
    assert m, f"{name} not in {elf.name}"
    return int(m.group(1), 16) & ~1


@needs_arm
@pytest.mark.parametrize(("name", "step_fn"), [("joint_ctrl", "jc_step_control"),
                                               ("joint_ctrl_pil", "jc_step_control"),
                                               ("flight_ctrl", "fc_app_step"),
                                               ("robot_ctrl", "rc_app_step")])
def test_image_boots_under_qemu(arm_build: Path, tmp_path: Path, name: str, step_fn: str) -> None:
    """The flashable image itself on qemu's STM32F405 (no bxCAN or RCC there:
    the drivers time out and carry on): reset, startup, SysTick and the
    application's step function with advancing time, and never a fault
    (every unused vector is Default_Handler, breakpointed)."""
    elf = arm_build / f"{name}.elf"
    step, fault = symbol(elf, step_fn), symbol(elf, "Default_Handler")
    sock = tmp_path / "gdb.sock"
    # We listen and qemu's gdbstub connects to us (chardev client): the
    # connection exists once accept() returns, no window between qemu
    # creating its socket file and listening on it.
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    listener.bind(str(sock))
    listener.listen(1)
    listener.settimeout(60.0)
    q = subprocess.Popen(
        ["qemu-system-arm", "-M", "netduinoplus2", "-nographic", "-monitor", "none",
         "-serial", "none", "-chardev", f"socket,id=g,path={sock}",
         "-gdb", "chardev:g", "-S", "-kernel", str(elf)],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        try:
            conn, _ = listener.accept()
        except TimeoutError:
            q.kill()
            pytest.fail(f"qemu did not connect: {q.stderr.read().decode() if q.stderr else ''}")
        finally:
            listener.close()
        gdb = GdbRemote(conn)
        assert gdb.cmd(f"Z0,{step:x},2") == "OK"
        assert gdb.cmd(f"Z0,{fault:x},2") == "OK"
        times: list[int] = []
        for i in range(12):
            if len(set(times)) >= 4:
                break
            if i:  # step off the breakpoint before continuing
                gdb.cmd(f"z0,{step:x},2")
                gdb.cmd("s")
                gdb.cmd(f"Z0,{step:x},2")
            stop = gdb.cmd("c")
            assert stop.startswith(("T05", "S05")), stop
            r = gdb.regs()
            assert r[15] != fault, f"{name}: fault, LR {r[14]:#x} SP {r[13]:#x}"
            assert r[15] == step, f"stopped at {r[15]:#x}"
            times.append(r[2] | (r[3] << 32))  # uint64 now_us: r2:r3 (AAPCS)
        gdb.close()
    finally:
        q.kill()
        q.wait(timeout=10)
    # A single step can land in an interrupt, which returns onto the same
    # breakpoint: the same call seen twice. Otherwise time only advances.
    assert len(set(times)) >= 4, times
    assert all(b >= a for a, b in zip(times, times[1:], strict=False)), times
