#!/usr/bin/env python3
"""Worst-case stack depth of each board image from gcc's call graphs
(``-fcallgraph-info=su``: one .ci file per object, static frame sizes and
direct call edges).

Objects per image come from the linker map (LOAD lines and archive members),
so static functions of other images never mix in. The result is the depth of
Reset_Handler -> main plus the deepest interrupt handler (all CAN/SysTick/ADC
interrupts share one priority: no nesting) plus the exception frame with FPU
context (26 words).

Assumptions, printed in the report: an indirect call from application or
main code goes through the HAL ops table and costs the deepest op (names
op_*, vh_*, hal_*, emit); an indirect call inside an op or a driver is one
of the drivers' hooks (irq_save/irq_restore, erase_kick; hw_poll is NULL on
the board); library functions without a call graph cost a fixed guess
(LIB_COST). Recursion is reported as unbounded.

usage: stack_report.py BUILD_DIR OUT_FILE STACK_BYTES IMAGE.elf...
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

ISRS = ("SysTick_Handler", "CAN1_TX_IRQHandler", "CAN1_RX0_IRQHandler", "ADC_IRQHandler",
        "TIM1_BRK_TIM9_IRQHandler")
EXC_FRAME_FPU = 26 * 4
OPS_RE = re.compile(r"^(op_|vh_|hal_(?!ops)|emit$)")
HOOKS_RE = re.compile(r"^(irq_save|irq_restore|erase_kick)$")
LIB_COST = {"memcpy": 16, "memset": 16, "memmove": 16, "memcmp": 16, "strlen": 8}
LIB_DEFAULT = 128  # libgcc/libm helpers (soft double, 64-bit division): a guess

NODE_RE = re.compile(r'node: \{ title: "([^"]+)" label: "([^"]*)"')
EDGE_RE = re.compile(r'edge: \{ sourcename: "([^"]+)" targetname: "([^"]+)"')
BYTES_RE = re.compile(r"\\n(\d+) bytes \((\w+)")


def objects_of(build: Path, elf: Path) -> list[Path]:
    """.ci files of the objects the linker map says went into elf."""
    mapf = elf.with_suffix(".map")
    text = mapf.read_text()
    cis = []
    for m in re.finditer(r"^LOAD (\S+\.obj)$", text, re.M):
        cis.append(build / (m.group(1)[: -len(".obj")] + ".ci"))
    for m in re.finditer(r"^lib/lib(\w+)\.a\((\S+)\.obj\)", text, re.M):
        found = list(build.glob(f"**/CMakeFiles/{m.group(1)}.dir/**/{m.group(2)}.ci"))
        cis.extend(found)
    return [c for c in dict.fromkeys(cis) if c.exists()]


def parse(cis: list[Path]):
    """{key: (bytes, kind, where)}, {key: [callee keys]}"""
    defined: dict[str, tuple[int, str, str]] = {}
    local: dict[Path, dict[str, str]] = {}
    raw_edges: list[tuple[Path, str, str]] = []
    count: dict[str, int] = {}
    per_file = []
    for ci in cis:
        text = ci.read_text(errors="replace")
        names = {}
        for m in NODE_RE.finditer(text):
            b = BYTES_RE.search(m.group(2))
            if b:
                names[m.group(1)] = (int(b.group(1)), b.group(2), m.group(2).split("\\n")[1])
        per_file.append((ci, names))
        for n in names:
            count[n] = count.get(n, 0) + 1
        for m in EDGE_RE.finditer(text):
            raw_edges.append((ci, m.group(1), m.group(2)))
    for ci, names in per_file:
        local[ci] = {}
        for n, v in names.items():
            key = n if count[n] == 1 else f"{n}@{ci.name}"
            local[ci][n] = key
            defined[key] = v
    edges: dict[str, list[str]] = {k: [] for k in defined}
    for ci, src, dst in raw_edges:
        skey = local[ci].get(src)
        if skey is None:
            continue
        dkey = local[ci].get(dst) or (dst if dst in defined else None)
        edges[skey].append(dkey if dkey else f"extern:{dst}")
    return defined, edges


def short(key: str) -> str:
    """Function name of a key (static functions are titled "file:name")."""
    return key.split("@")[0].rsplit(":", 1)[-1]


def analyse(defined, edges):
    ops = [k for k in defined if OPS_RE.match(short(k))]
    hooks = [k for k in defined if HOOKS_RE.match(short(k))]
    indirect = ops + hooks
    memo: dict[tuple[str, bool], tuple[int, list[str]]] = {}
    assumptions: set[str] = set()
    unbounded: set[str] = set()

    def depth(k: str, stack: tuple[str, ...], in_op: bool = False) -> tuple[int, list[str]]:
        if (k, in_op) in memo:
            return memo[(k, in_op)]
        if k.startswith("extern:"):
            name = k[len("extern:"):]
            if name == "__indirect_call":
                best = (0, ["<indirect: none>"])
                for t in hooks if in_op else ops:
                    if t in stack:
                        continue
                    d = depth(t, stack, True)
                    if d[0] > best[0]:
                        best = d
                return best[0], ["<indirect>"] + best[1]
            cost = LIB_COST.get(name, LIB_DEFAULT)
            assumptions.add(f"{name}: {cost} B (library, no call graph)")
            return cost, [f"{name} (lib, {cost})"]
        if k in stack:
            unbounded.add(k)
            return 0, [f"{k} (recursion)"]
        own, _, where = defined[k]
        best = (0, [])
        # Driver code (board HAL) only reaches hooks through pointers.
        src = where.split(":")[0]
        drv = in_op or ("/firmware/hal/stm32f4/" in src
                        and not src.split("/")[-1].startswith("main_"))
        for c in edges.get(k, []):
            d = depth(c, stack + (k,), drv)
            if d[0] > best[0]:
                best = d
        r = (own + best[0], [f"{short(k)} ({own}, {where})"] + best[1])
        memo[(k, in_op)] = r
        return r

    return depth, indirect, assumptions, unbounded


def main(argv: list[str]) -> int:
    if len(argv) < 5:
        print(__doc__.strip().splitlines()[-1], file=sys.stderr)
        return 2
    build, out, stack_bytes = Path(argv[1]), Path(argv[2]), int(argv[3])
    lines = [f"# worst-case stack per image (gcc -fcallgraph-info=su); "
             f"main stack {stack_bytes} B", ""]
    for elf in map(Path, argv[4:]):
        defined, edges = parse(objects_of(build, elf))
        depth, indirect, assumptions, unbounded = analyse(defined, edges)
        if "Reset_Handler" not in defined:
            lines.append(f"image {elf.stem} worst_bytes -1 (no call graph)")
            continue
        main_d = depth("Reset_Handler", ())
        isr = max((depth(i, ()) for i in ISRS if i in defined), default=(0, []))
        total = main_d[0] + isr[0] + EXC_FRAME_FPU
        lines.append(f"image {elf.stem} worst_bytes {total} stack_bytes {stack_bytes} "
                     f"thread {main_d[0]} isr {isr[0]} exc_frame {EXC_FRAME_FPU}"
                     f"{' UNBOUNDED' if unbounded else ''}")
        lines += ["  thread path:"] + [f"    {p}" for p in main_d[1]]
        lines += ["  deepest interrupt:"] + [f"    {p}" for p in isr[1]]
        lines.append(f"  indirect-call targets: {', '.join(sorted(short(k) for k in indirect))}")
        for a in sorted(assumptions):
            lines.append(f"  assumed {a}")
        for u in sorted(unbounded):
            lines.append(f"  recursion through {u}")
        lines.append("")
    out.write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
