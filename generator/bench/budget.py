"""The control step's share of a control period on two target parts, with the flash's cost.

The cycle model (``cycle_model``) prices the executed instructions at zero wait states: it
takes the flash's wait states as hidden by the part's prefetch and cache. That holds for short
loops, not for this step: it is straight-line code (the generated kernels), about 64 kB of
instructions fetched per step at r = 2 from about 21 kB of distinct code, far beyond the
STM32F4's 1 KiB of flash cache. So beside the model's figure this module gives a pessimistic
bound: every entry of the instruction stream into another flash line (``exec_trace``'s
``line_entries``, counted over QEMU's execution log) stalls the core for the line's whole
access time beyond the model's, none of it overlapped with execution and none of it hit in the
cache:

    bound cycles = model cycles + stall cycles per line × line fetches.

The parts (``PARTS``), their clocks and flash figures:

- STM32F407 (Cortex-M4F) at 168 MHz: 5 wait states at 2.7-3.6 V (RM0090, Table 10: 150 <
  HCLK ≤ 168 MHz), the flash read 128 bits wide, an ART accelerator with 64 lines of 128 bits
  of instruction cache (1 KiB) and a prefetch buffer on the I-Code bus (RM0090 §3.2). A line
  read takes 6 HCLK cycles, 5 more than the zero-wait-state model: 5 stall cycles per 16-byte
  line.
- STM32H743 (Cortex-M7) at 400 MHz: the flash on the AXI bus at 200 MHz, 2 wait states at
  VOS1 for an AXI clock of 185-210 MHz (RM0433, Table 17: LATENCY = 2, WRHIGHFREQ = 2), a
  256-bit flash word; the core's 16 KiB L1 instruction cache with 32-byte lines. A line fill:
  the flash word in 3 AXI cycles, then the line's four 64-bit beats, 7 AXI cycles = 14 core
  cycles per 32-byte line (the bus matrix's own latency not counted).

Split mode (one board per arm, ``runtime_c`` ``board_*``): the split-mode firmware
(``runtime_c/firmware/main.c``, FW_SPLIT) runs every board in one image; a step's figures are
the slowest board's (its ``board_step_measure`` + ``board_step_torque``), the boards running in
parallel. ``rows`` turns ``on_target.run_one`` results (with ``cycles``) into the table's rows;
``on_target.budget_runs`` makes them (QEMU, about a minute at r = 2).
"""

from __future__ import annotations

from dataclasses import dataclass

PERIODS = (1e-3, 7e-3)
"""The periods of the budget (s): 1 kHz, today's torque-controlled arms; 7 ms, the paper's."""


@dataclass(frozen=True)
class FlashPart:
    """A part's clock and the flash figures of the pessimistic bound."""

    target: str
    """The firmware target (``firmware.TARGETS``) the part's core is."""
    part: str
    clock_hz: float
    wait_states: int
    line_bytes: int
    """The line one fetch brings: the flash line (F4) or the I-cache line (M7)."""
    stall_cycles: float
    """Core cycles one line fetch adds to the model's in the bound."""
    cache: str
    source: str


PARTS = {
    "m4f": FlashPart(
        "m4f",
        "STM32F407 (Cortex-M4F)",
        168e6,
        5,
        16,
        5.0,
        "ART accelerator: 64 lines of 128 bits (1 KiB) + prefetch",
        "RM0090 Table 10 (5 WS at 150-168 MHz, 2.7-3.6 V), §3.2 (ART, 128-bit flash bus)",
    ),
    "m7": FlashPart(
        "m7",
        "STM32H743 (Cortex-M7)",
        400e6,
        2,
        32,
        14.0,
        "16 KiB L1 I-cache, 32-byte lines",
        "RM0433 Table 17 (LATENCY 2 at ACLK 185-210 MHz, VOS1), 256-bit flash word, AXI 200 MHz",
    ),
}


@dataclass(frozen=True)
class SramExecution:
    """A configuration in which the bound has no stall: the step's code run from SRAM."""

    part: str
    target: str
    """The firmware target (``firmware.TARGETS``) the part's core is."""
    stall_per_literal_load: float
    """Core cycles a load from a literal pool adds in the bound: the pools lie in the code, so
    the load's D-bus access and the I-bus fetches meet at SRAM1's one port of the bus matrix;
    it waits for the fetch under way and displaces the next (two cycles at zero wait
    states)."""
    text: str
    """What it takes and what stalls (the report's wording)."""
    source: str


SRAM = SramExecution(
    "STM32F407 (Cortex-M4F)",
    "m4f",
    2.0,
    "the step's code copied at start-up into SRAM1, remapped at 0x0000 0000 (SYSCFG_MEMRMP "
    "MEM_MODE = 11), so that the core fetches it on its I-Code bus at zero wait states; its "
    "constant tables, the controller, its scratch and the stack in the 64 KiB CCM data RAM "
    "(D-bus only, zero wait states), so that the only data access that meets a fetch at SRAM1's "
    "port is a load from a literal pool in the code: the bound is the model's cycles + 2 per "
    "such load; SRAM1 holds 112 KiB",
    "RM0090: the bus matrix (I-bus to code memory, CCM on the D-bus only), the embedded SRAM "
    "(accessed at CPU speed with zero wait states) and the boot configuration's physical remap",
)
"""The F407 with the step in RAM: the pessimistic bound's line stalls removed by construction."""


def bound_cycles(model_cycles: float, line_fetches: float, part: FlashPart) -> float:
    """The pessimistic bound: every line fetch stalls ``part.stall_cycles``."""
    return model_cycles + part.stall_cycles * line_fetches


def period_shares(cycles: float, clock_hz: float) -> list[float]:
    """The fraction of each of ``PERIODS`` that ``cycles`` at ``clock_hz`` take."""
    return [cycles / clock_hz / period for period in PERIODS]


def row(res: dict) -> dict:
    """One table row from an ``on_target.run_one`` result with its execution-log figures."""
    part = PARTS[res["target"]]
    fetches = res["line_entries"][str(part.line_bytes)]
    bound = bound_cycles(res["cycles_mean"], fetches, part)
    return {
        "r": res["r"],
        "mode": res["mode"],
        "target": res["target"],
        "part": part.part,
        "clock_hz": part.clock_hz,
        "instructions": res["trace_instructions_mean"],
        "cycles": res["cycles_mean"],
        "shares": period_shares(res["cycles_mean"], part.clock_hz),
        "fetched_bytes": res["fetched_bytes"],
        "line_bytes": part.line_bytes,
        "line_fetches": fetches,
        "distinct_lines": res["distinct_lines"][str(part.line_bytes)],
        "bound_cycles": bound,
        "bound_shares": period_shares(bound, part.clock_hz),
        **(_sram_bound(res) if res["target"] == SRAM.target and "literal_loads" in res else {}),
    }


def _sram_bound(res: dict) -> dict:
    """The bound with the step in SRAM (``SRAM``): the model's cycles and the literal loads'."""
    cycles = res["cycles_mean"] + SRAM.stall_per_literal_load * res["literal_loads"]
    return {
        "literal_loads": res["literal_loads"],
        "sram_bound_cycles": cycles,
        "sram_bound_shares": period_shares(cycles, PARTS[SRAM.target].clock_hz),
    }


def rows(results: list[dict]) -> list[dict]:
    """The table's rows, single board before split, M4F before M7, by r."""
    order = {"single": 0, "split": 1}
    return [
        row(res) for res in sorted(results, key=lambda x: (x["r"], order[x["mode"]], x["target"]))
    ]


def spaced(x: float) -> str:
    """A whole number with a space between thousands (the README's style)."""
    return f"{x:,.0f}".replace(",", " ")


def _pct(shares: list[float]) -> str:
    return " | ".join(f"{100 * s:.1f} %" for s in shares)


def table(budget: list[dict]) -> str:
    """The Markdown table of ``rows``."""
    periods = " | ".join(f"% of {p * 1e3:g} ms" for p in PERIODS)
    lines = [
        f"| r | mode | part @ clock | instructions / step | cycles (model, flash hidden) | "
        f"{periods} | line fetches / step (distinct lines) | bound cycles | {periods} |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for b in budget:
        mode = "one board per arm (slowest board)" if b["mode"] == "split" else "single board"
        lines.append(
            f"| {b['r']} | {mode} | {b['part']} @ {b['clock_hz'] / 1e6:.0f} MHz | "
            f"{spaced(b['instructions'])} | {spaced(b['cycles'])} | {_pct(b['shares'])} | "
            f"{spaced(b['line_fetches'])} × {b['line_bytes']} B ({spaced(b['distinct_lines'])}) | "
            f"{spaced(b['bound_cycles'])} | {_pct(b['bound_shares'])} |"
        )
    return "\n".join(lines)


def parts_text() -> str:
    """The bound's assumptions, one line per part, for the report."""
    return "\n".join(
        f"- {p.part} @ {p.clock_hz / 1e6:.0f} MHz: {p.wait_states} wait states, {p.cache}; "
        f"{p.stall_cycles:g} stall cycles per {p.line_bytes}-byte line fetch ({p.source})."
        for p in PARTS.values()
    ) + (f"\n- {SRAM.part}, code in SRAM: {SRAM.text} ({SRAM.source}).")
