"""QEMU's execution log of a firmware run, read back into executed instructions per call.

``qemu-system-arm -d in_asm,exec,nochain`` prints every translated block's instructions once
("IN:" and one line per instruction, address, encoding, mnemonic, operands) and one "Trace"
line per execution of a block (its host address and guest pc; ``nochain`` makes every
execution print). Replaying the Trace lines over the blocks gives the executed instruction
stream, independently of ``-icount``: ``calls`` cuts it into the calls of one function (from
the block at its entry to the first block back in the caller), with the instruction count and
the mnemonic histogram of each, and how many of its branches were taken (a block whose
successor does not start right after it), its loads from literal pools (``literal_loads``);
and what the core fetched for it: the bytes of its
executed instructions and, for each line size of ``LINE_BYTES`` (a flash line of the STM32F4,
16 bytes, and an instruction-cache line of the Cortex-M7, 32 bytes), how many times the stream
entered a line other than the one it was in (``line_entries``: a line fetch each, when nothing
is cached), how many of those entries a taken branch made, and the distinct lines it touched.
"""

from __future__ import annotations

import re
import subprocess
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

_INSN = re.compile(r"^0x([0-9a-f]+):\s+((?:[0-9a-f]{4} ?){1,2})\s+(\S+)\s*(.*)$")
_REGLIST = re.compile(r"\{([^}]*)\}")
_MULTI = ("ldm", "stm", "push", "pop", "vldm", "vstm", "vpush", "vpop")
_TRACE = re.compile(r"^Trace \d+: (0x[0-9a-f]+) \[[0-9a-f]+/([0-9a-f]+)/")
LINE_BYTES = (16, 32)
"""Line sizes of the fetch counts: the STM32F4's 128-bit flash line, the M7's I-cache line."""


@dataclass
class Call:
    """One call: its instructions, their mnemonics, and its taken branches (blocks whose
    successor does not start right after them)."""

    instructions: int = 0
    mnemonics: Counter = field(default_factory=Counter)
    branches_taken: int = 0
    fetched_bytes: int = 0
    line_entries: Counter = field(default_factory=Counter)
    """Per line size: entries of the instruction stream into another line (line fetches)."""
    branch_line_entries: Counter = field(default_factory=Counter)
    """Per line size: the entries a taken branch made (the rest follow on sequentially)."""
    lines: dict = field(default_factory=dict)
    """Per line size: the set of distinct lines the call's instructions lie in."""
    literal_loads: int = 0
    """Executed loads relative to the pc (literal pools: constants stored among the code,
    read on the data side of the bus from the code's memory)."""

    def __add__(self, other: Call) -> Call:
        """Two calls as one (a board's measure and torque of one step)."""
        return Call(
            self.instructions + other.instructions,
            self.mnemonics + other.mnemonics,
            self.branches_taken + other.branches_taken,
            self.fetched_bytes + other.fetched_bytes,
            self.line_entries + other.line_entries,
            self.branch_line_entries + other.branch_line_entries,
            {b: self.lines.get(b, set()) | other.lines.get(b, set()) for b in LINE_BYTES},
            self.literal_loads + other.literal_loads,
        )

    def distinct_lines(self, line_bytes: int) -> int:
        return len(self.lines.get(line_bytes, ()))


def block_lines(block: list[tuple[int, int, str]], line_bytes: int) -> tuple[int, ...]:
    """The lines of ``line_bytes`` a block's instructions occupy, in order, each once (an
    instruction straddling a line boundary occupies both)."""
    out: list[int] = []
    for addr, size, _ in block:
        for line in range(addr // line_bytes, (addr + size - 1) // line_bytes + 1):
            if not out or out[-1] != line:
                out.append(line)
    return tuple(out)


def key(mnemonic: str, operands: str) -> str:
    """The instruction's class key: the mnemonic, with ``.64`` for VLDR / VSTR / VMOV of a
    double register and ``#N`` (registers moved) for a multiple load / store, the two
    things the cycle tables (``cycle_model``) tell apart beyond the mnemonic."""
    base = mnemonic.split(".")[0]
    if base in ("vldr", "vstr", "vmov") and re.search(r"\bd\d+", operands):
        return mnemonic + ".64"
    if base.startswith(_MULTI):
        m = _REGLIST.search(operands)
        count = 0
        for item in m.group(1).split(",") if m else []:
            lo, _, hi = item.strip().partition("-")
            count += int(hi[1:]) - int(lo[1:]) + 1 if hi else 1
        pc = " pc" in operands or "{pc" in operands
        return f"{mnemonic}#{count}" + (".pc" if pc else "")
    return mnemonic


def is_literal_load(mnemonic: str, operands: str) -> bool:
    """Whether the instruction loads relative to the pc (``ldr r0, [pc, #8]``, ``vldr s0, [pc,
    #-16]``): a read of the code's own memory on the data side."""
    return mnemonic.split(".")[0].startswith(("ldr", "vldr")) and "[pc" in operands.replace(" ", "")


def symbols(elf: str | Path) -> dict[str, tuple[int, int]]:
    """[start, end) of every function symbol of the ELF (arm-none-eabi-nm -S, Thumb bit off)."""
    out = subprocess.run(
        ["arm-none-eabi-nm", "-S", "--defined-only", str(elf)],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    table = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "tT":
            start = int(parts[0], 16) & ~1
            table[parts[3]] = (start, start + int(parts[1], 16))
    return table


def calls(log: str | Path, entry: int, caller: tuple[int, int]) -> list[Call]:
    """The calls of the function at ``entry``, each ending at the first block that starts in
    ``caller`` ([start, end)), from the execution log ``log``."""
    blocks: dict[str, list[tuple[int, int, str]]] = {}
    literals: dict[str, int] = {}
    pending: list[tuple[int, int, str]] | None = None
    pending_literals = 0
    result: list[Call] = []
    current: Call | None = None
    last: list[tuple[int, int, str]] | None = None
    lines_of: dict[str, dict[int, tuple[int, ...]]] = {}
    last_line = dict.fromkeys(LINE_BYTES, -1)
    with open(log, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.startswith("IN:"):
                pending, pending_literals = [], 0
                continue
            m = _INSN.match(line)
            if m and pending is not None:
                size = 2 * len(m.group(2).split())
                pending.append((int(m.group(1), 16), size, key(m.group(3), m.group(4))))
                pending_literals += is_literal_load(m.group(3), m.group(4))
                continue
            m = _TRACE.match(line)
            if not m:
                continue
            host, pc = m.group(1), int(m.group(2), 16)
            if pending:
                blocks[host], literals[host] = pending, pending_literals
                lines_of.pop(host, None)  # a block translated anew at a host address in use
            pending = None
            block = blocks.get(host)
            if block is None:
                continue
            taken = last is not None and pc != last[-1][0] + last[-1][1]
            if current is not None and taken:
                current.branches_taken += 1
            if pc == entry and current is None:
                current = Call(lines={b: set() for b in LINE_BYTES})
            elif current is not None and caller[0] <= pc < caller[1]:
                result.append(current)
                current, last = None, None
                continue
            if current is not None:
                current.instructions += len(block)
                current.literal_loads += literals.get(host, 0)
                current.mnemonics.update(insn[2] for insn in block)
                if host not in lines_of:
                    lines_of[host] = {b: block_lines(block, b) for b in LINE_BYTES}
                for b, seq in lines_of[host].items():
                    entered = len(seq) - (seq[0] == last_line[b])
                    current.line_entries[b] += entered
                    if taken and seq[0] != last_line[b]:
                        current.branch_line_entries[b] += 1
                    current.lines[b].update(seq)
                    last_line[b] = seq[-1]
                current.fetched_bytes += sum(insn[1] for insn in block)
                last = block
    return result
