"""The target's budget (generator/bench/budget.py, issue 29 item 5): the arithmetic of the
period shares and of the pessimistic flash bound against a hand computation, and the fetch
counts the bound uses (``exec_trace``'s line entries) on a hand-made execution log."""

from __future__ import annotations

import pytest

from generator.bench import budget, exec_trace


def _result(target: str, cycles: float, entries16: float, entries32: float, mode="single"):
    """An ``on_target.run_one`` result with only what ``budget.row`` reads."""
    return {
        "r": 2,
        "target": target,
        "mode": mode,
        "trace_instructions_mean": 18552.0,
        "cycles_mean": cycles,
        "fetched_bytes": 64000.0,
        "line_entries": {"16": entries16, "32": entries32},
        "distinct_lines": {"16": 1338.0, "32": 698.0},
    }


def test_the_bound_and_the_shares_are_the_hand_computation():
    # STM32F407 at 168 MHz, 5 stall cycles per 16-byte line fetch:
    #   model 29 558 cycles / 168e6 Hz = 175.94 µs: 17.594 % of 1 ms, 2.513 % of 7 ms;
    #   bound 29 558 + 5 × 5 293 = 56 023 cycles = 333.47 µs: 33.347 % of 1 ms, 4.764 % of 7 ms.
    m4f = budget.row(_result("m4f", 29558.0, 5293.0, 3006.0))
    assert m4f["line_fetches"] == 5293.0 and m4f["line_bytes"] == 16
    assert m4f["bound_cycles"] == 56023.0
    assert m4f["shares"] == pytest.approx([0.175940, 0.025134], abs=1e-6)
    assert m4f["bound_shares"] == pytest.approx([0.333470, 0.047639], abs=1e-6)
    # STM32H743 at 400 MHz, 14 stall cycles per 32-byte line fill:
    #   model 27 430 cycles = 68.575 µs: 6.8575 % of 1 ms; bound 27 430 + 14 × 3 006 = 69 514
    #   cycles = 173.785 µs: 17.3785 % of 1 ms, 2.4826 % of 7 ms.
    m7 = budget.row(_result("m7", 27430.0, 4834.0, 3006.0))
    assert m7["line_fetches"] == 3006.0 and m7["line_bytes"] == 32
    assert m7["bound_cycles"] == 69514.0
    assert m7["shares"][0] == pytest.approx(0.068575, abs=1e-6)
    assert m7["bound_shares"] == pytest.approx([0.173785, 0.024826], abs=1e-6)


def test_the_parts_are_the_reference_manuals_figures():
    f4, h7 = budget.PARTS["m4f"], budget.PARTS["m7"]
    # RM0090 Table 10: 5 wait states at 168 MHz, 2.7-3.6 V; a 128-bit line in 6 HCLK cycles
    assert (f4.clock_hz, f4.wait_states, f4.line_bytes, f4.stall_cycles) == (168e6, 5, 16, 5)
    # RM0433 Table 17: LATENCY 2 at a 200 MHz AXI clock; (3 + 4 beats) AXI cycles × 400 / 200
    assert (h7.clock_hz, h7.wait_states, h7.line_bytes) == (400e6, 2, 32)
    assert h7.stall_cycles == (h7.wait_states + 1 + 4) * 400 / 200
    assert budget.PERIODS == (1e-3, 7e-3)


def test_rows_put_the_single_board_first_and_the_table_has_every_row():
    rows = budget.rows(
        [
            _result("m7", 21262.0, 3825.0, 2072.0, "split"),
            _result("m4f", 29558.0, 5293.0, 3006.0),
            _result("m7", 27430.0, 4834.0, 3006.0),
            _result("m4f", 23144.0, 4160.0, 2221.0, "split"),
        ]
    )
    assert [(b["mode"], b["target"]) for b in rows] == [
        ("single", "m4f"),
        ("single", "m7"),
        ("split", "m4f"),
        ("split", "m7"),
    ]
    text = budget.table(rows)
    assert len(text.splitlines()) == 2 + 4
    assert "| 17.6 % | 2.5 % |" in text and "| 56 023 | 33.3 % | 4.8 % |" in text


def _insn(addr: int, size: int, mnemonic: str = "vadd.f32") -> str:
    code = "f000 f800" if size == 4 else "b580"
    return f"0x{addr:08x}:  {code}  {mnemonic} s0, s0, s1"


def _trace(pc: int, host: int) -> str:
    return f"Trace 0: 0x{host:x} [00000000/{pc:08x}/0/0]"


def _one_call(tmp_path, blocks: list[tuple[int, int, list[str]]], executed: list[int]):
    """The one call of the function at 0x2000 from main (0x1000) in a log of ``blocks``
    ((pc, host, instruction lines), each translated on its first execution) executed in the
    order ``executed`` (pcs) after main's block, then back in main."""
    log = ["IN: main", _insn(0x1000, 4, "bl"), "", _trace(0x1000, 0x7F0010)]
    seen, by_pc = set(), {pc: (host, lines) for pc, host, lines in blocks}
    for pc in executed:
        host, lines = by_pc[pc]
        if pc not in seen:
            log += ["IN: f", *lines, ""]
            seen.add(pc)
        log.append(_trace(pc, host))
    log.append(_trace(0x1000, 0x7F0010))
    path = tmp_path / "exec.log"
    path.write_text("\n".join(log) + "\n")
    (call,) = exec_trace.calls(path, 0x2000, (0x1000, 0x1100))
    return call


def test_line_entries_count_each_new_line_of_the_executed_stream(tmp_path):
    """main (0x1000) calls a function whose block A (0x2000-0x2013, five 4-byte instructions)
    branches to block B (0x2030-0x2041: a 2-byte then four 4-byte instructions, the last one
    straddling 0x2040) and back to A, then returns. 16-byte lines: A enters 0x200, 0x201; B
    0x203, 0x204 (by a branch); A again 0x200, 0x201 (by a branch): 6 entries, 2 by branches,
    4 distinct. 32-byte lines: A 0x100; B 0x101, 0x102; A 0x100: 4 entries, 2 by branches, 3
    distinct. 58 bytes fetched, 15 instructions."""
    a = [_insn(0x2000 + 4 * k, 4) for k in range(5)]
    b = [_insn(0x2030, 2)] + [_insn(0x2032 + 4 * k, 4) for k in range(4)]
    call = _one_call(
        tmp_path, [(0x2000, 0x7F0020, a), (0x2030, 0x7F0030, b)], [0x2000, 0x2030, 0x2000]
    )
    assert call.instructions == 15 and call.fetched_bytes == 58
    assert dict(call.line_entries) == {16: 6, 32: 4}
    assert dict(call.branch_line_entries) == {16: 2, 32: 2}
    assert (call.distinct_lines(16), call.distinct_lines(32)) == (4, 3)
    both = call + call
    assert both.line_entries[16] == 12 and both.distinct_lines(16) == 4


def test_the_sram_bound_prices_the_literal_loads_by_hand():
    """The F407 with the step in SRAM1: the model's cycles + 2 per literal-pool load. 23 138 +
    2 × 529 = 24 196 cycles / 168 MHz = 144.02 µs: 14.402 % of 1 ms, 2.057 % of 7 ms. The M7
    row carries no such figure (its part is not the configuration's)."""
    res = dict(_result("m4f", 23138.0, 4025.0, 2312.0), literal_loads=529.0)
    m4f = budget.row(res)
    assert m4f["sram_bound_cycles"] == 24196.0
    assert m4f["sram_bound_shares"] == pytest.approx([0.144024, 0.020575], abs=1e-6)
    assert "sram_bound_cycles" not in budget.row(
        dict(_result("m7", 1.0, 1.0, 1.0), literal_loads=9)
    )
    assert budget.SRAM.target == "m4f" and budget.SRAM.stall_per_literal_load == 2.0


def test_literal_loads_are_the_pc_relative_loads_of_the_executed_stream(tmp_path):
    """A block of four instructions, two of them loads from a literal pool (an ``ldr`` and a
    ``vldr`` relative to the pc) and one a load through a register (not a literal), executed
    twice in one call: 4 literal loads."""
    block = [
        "0x00002000:  4a02       ldr r2, [pc, #8]",
        "0x00002002:  ed9f 0a03  vldr s0, [pc, #12]",
        "0x00002006:  6813       ldr r3, [r2, #0]",
        "0x00002008:  e7fa       b #0x2000",
    ]
    call = _one_call(tmp_path, [(0x2000, 0x7F0020, block)], [0x2000, 0x2000])
    assert call.instructions == 8 and call.literal_loads == 4
    assert exec_trace.is_literal_load("vldr.64", "d0, [pc, #-16]")
    assert not exec_trace.is_literal_load("ldr", "r0, [sp, #4]")
    assert not exec_trace.is_literal_load("str", "r0, [pc, #4]")
