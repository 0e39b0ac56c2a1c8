#!/usr/bin/env bash
# The firmware's figures: flash and static RAM (from the ELF), worst stack depth (painting, at
# run time), instructions per tick for each scheme (QEMU -icount, PIL runs of the realistic
# 38.1 mm step) and the cost of the law and signal chain in f64 and f32 on the Cortex-M4F.
# Cycles assume 1 cycle per instruction (see docs/FIRMWARE.md). Needs qemu-system-arm,
# llvm-size (or arm-none-eabi-size) and python3.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$here/../.."
(cd "$here" && cargo build --release --quiet)
elf="$here/target/thumbv7em-none-eabihf/release/pneubench-mcu"
size_tool=""
for tool in llvm-size arm-none-eabi-size rust-size; do
    if command -v "$tool" >/dev/null 2>&1; then size_tool="$tool"; break; fi
done
if [ -z "$size_tool" ]; then
    echo "measure.sh needs llvm-size or arm-none-eabi-size (binutils-arm-none-eabi)" >&2
    exit 1
fi
(cd "$root" && cargo build --release --quiet -p pneubench-cli)
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
for scheme in smc1 smc2 smc3; do
    cat >"$work/$scheme.toml" <<TOML
[plant]
valve = "fopdt"
static_friction_n = 0.9
pressure_sensor_noise_pa = 400.0
load_cell_noise_n = 0.05
[controller]
scheme = "$scheme"
[trajectory]
target_mm = 38.1
[run]
control = "sampled"
duration_s = 2.0
seed = 7
TOML
    bench=0
    if [ "$scheme" = smc2 ]; then bench=200; fi
    "$root/target/release/pneubench" pil "$work/$scheme.toml" --out "$work/$scheme" \
        --firmware "$elf" --bench "$bench" >/dev/null
done
"$size_tool" -A "$elf" >"$work/size.txt"
python3 - "$work" <<'PY'
import json, sys, pathlib
work = pathlib.Path(sys.argv[1])
sections = {}
for line in (work / "size.txt").read_text().splitlines():
    parts = line.split()
    if len(parts) >= 3 and parts[0].startswith(".") and parts[1].isdigit():
        sections[parts[0]] = int(parts[1])
flash = sum(sections.get(s, 0) for s in (".vector_table", ".text", ".rodata", ".data"))
ram = sum(sections.get(s, 0) for s in (".data", ".bss", ".uninit"))
print(f"flash (vector table + text + rodata + data): {flash} bytes ({flash / 1024:.1f} KiB)")
print(f"static RAM (data + bss + uninit): {ram} bytes ({ram / 1024:.1f} KiB)")
print("per scheme (PIL run of the realistic 38.1 mm step, 2001 ticks, QEMU -icount shift=3):")
print("scheme  instr/tick mean  max     stack bytes  168 MHz M4F: mean us (max)  80 MHz PIC32: mean us (max)")
figures = {}
for scheme in ("smc1", "smc2", "smc3"):
    f = json.loads((work / scheme / "firmware.json").read_text())
    figures[scheme] = f
    mean, peak = f["instructions_per_tick_mean"], f["instructions_per_tick_max"]
    print(f"{scheme}    {mean:>15.0f}  {peak:>6.0f}  {f['stack_used_bytes']:>11}  "
          f"{mean / 168:>15.1f} ({peak / 168:.1f})  {mean / 80:>22.1f} ({peak / 80:.1f})")
print("law + signal chain per evaluation, instructions (timing harness subtracted):")
print("scheme  core f64  generic f64  generic f32")
bench = figures["smc2"]["bench_per_evaluation"]
for row in bench["law_and_chain"]:
    print(f"smc{row['scheme']}    {row['core_f64_instructions']:>8.0f}  "
          f"{row['generic_f64_instructions']:>11.0f}  {row['generic_f32_instructions']:>11.0f}")
print("calibration: a loop of 2 instructions (subs, bne) measures "
      f"{bench['calibration_instructions_per_two_instruction_loop']:.4f} instructions per iteration")
print(f"stack at start-up (building the firmware's state): {figures['smc2']['stack_boot_bytes']} bytes; "
      f"reserved: {figures['smc2']['stack_reserved_bytes']} bytes")
print("1 ms budget = 168000 cycles at 168 MHz, 80000 at 80 MHz (1 cycle per instruction assumed)")
PY
