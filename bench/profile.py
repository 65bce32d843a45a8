"""Where a command's CPU time goes, by source file and line: samples the command with
`perf record` (the software cpu-clock event, which works in guests where the cycle counter
does not), maps each sample in the command's own executable to a source line with
`addr2line` (the release profile keeps line tables: `debug = 1`), and prints markdown
tables: the share of all samples outside the executable, by shared object (libm, libc, the
kernel), then the share of the executable's samples by file and by line. Inlined code counts
where it was written, so the batch kernel's time splits into the dynamics, the road, the
powers and so on.

With `--instructions` it also disassembles the function instance (symbol) that holds the
most samples and splits its samples by kind of instruction (vector arithmetic, loads and
stores, broadcasts, scalar f64, ...), with how many instructions of each kind it has. A
timer sample falls on the instruction the processor was waiting to retire, so a kind's share
says where the time is spent, not which unit is busy.

    usage: python3 bench/profile.py [--seconds S] [--lines N] [--instructions] -- COMMAND [ARG...]
    e.g.   python3 bench/profile.py --seconds 25 -- target/release/speed-advisor optimize \\
               --objective paper --shape trapezoid --seed 1 --params-file params/paper-bounds.yaml --json

Needs `perf` (Debian's linux-perf) and `addr2line`, `readelf`, `nm` and `objdump` (binutils).
The command runs for at most S seconds (default 25), so a long run is sampled over its start."""

import argparse
import bisect
import collections
import os
import re
import shutil
import subprocess
import sys
import tempfile

parser = argparse.ArgumentParser()
parser.add_argument("--seconds", type=float, default=25.0)
parser.add_argument("--lines", type=int, default=30, help="how many source lines to list")
parser.add_argument("--instructions", action="store_true",
                    help="also split the hottest function's samples by kind of instruction")
parser.add_argument("command", nargs=argparse.REMAINDER)
args = parser.parse_args()
command = args.command[1:] if args.command[:1] == ["--"] else args.command
if not command:
    sys.exit("usage: profile.py [--seconds S] [--lines N] [--instructions] -- COMMAND [ARG...]")
for tool in ("perf", "addr2line", "readelf", "nm", "objdump"):
    if shutil.which(tool) is None:
        sys.exit(f"profile.py needs {tool}")
binary = os.path.realpath(shutil.which(command[0]) or command[0])

with tempfile.TemporaryDirectory() as tmp:
    data = os.path.join(tmp, "perf.data")
    subprocess.run(["perf", "record", "-q", "-e", "cpu-clock", "-F", "1999", "-o", data, "--",
                    "timeout", str(args.seconds), *command],
                   stdout=subprocess.DEVNULL, check=False, timeout=args.seconds + 120)
    script = subprocess.run(["perf", "script", "-i", data, "-F", "ip,dso", "--show-mmap-events"],
                            capture_output=True, text=True, check=True, timeout=600).stdout

# Where the executable's code was mapped (runtime address, file offset), and which sampled
# addresses fall in it.
mmap = re.compile(r"PERF_RECORD_MMAP2? .*\[(0x[0-9a-f]+)\((0x[0-9a-f]+)\) @ (0x[0-9a-f]+) .*\]: r-xp (\S+)")
maps, ips, total = [], collections.Counter(), 0
# Samples outside the executable, by shared object (libm's sin_cos, libc, the kernel): the
# tables below split only the executable's own.
elsewhere = collections.Counter()
for line in script.splitlines():
    m = mmap.search(line)
    if m:
        if os.path.realpath(m.group(4)) == binary:
            maps.append(tuple(int(g, 16) for g in m.groups()[:3]))
        continue
    parts = line.split()
    if len(parts) >= 2 and parts[1].startswith("("):
        total += 1
        dso = parts[1].strip("()")
        if os.path.realpath(dso) == binary:
            ips[int(parts[0], 16)] += 1
        else:
            elsewhere[os.path.basename(dso)] += 1
if not maps or not ips:
    sys.exit(f"no samples in {binary}")

# File offset -> virtual address, from the executable's loadable segments.
segments = []
for line in subprocess.run(["readelf", "-lW", binary], capture_output=True, text=True, check=True).stdout.splitlines():
    f = line.split()
    if f[:1] == ["LOAD"]:
        segments.append((int(f[1], 16), int(f[2], 16), int(f[4], 16)))


def vaddr(ip):
    for start, size, pgoff in maps:
        if start <= ip < start + size:
            offset = ip - start + pgoff
            for seg_off, seg_vaddr, seg_size in segments:
                if seg_off <= offset < seg_off + seg_size:
                    return offset - seg_off + seg_vaddr
    return None


addresses = [(n, vaddr(ip)) for ip, n in ips.items()]
addresses = [(n, a) for n, a in addresses if a is not None]
lines = subprocess.run(["addr2line", "-e", binary], input="".join(f"{a:#x}\n" for _, a in addresses),
                       capture_output=True, text=True, check=True, timeout=600).stdout.splitlines()
by_file, by_line = collections.Counter(), collections.Counter()
root = os.path.dirname(os.path.dirname(os.path.abspath(__file__))) + os.sep
for (n, _), loc in zip(addresses, lines):
    loc = loc.split(" ")[0].replace(root, "")
    loc = re.sub(r"^/rustc/[0-9a-f]+/library/", "std: ", loc)
    by_line[loc] += n
    by_file[loc.rsplit(":", 1)[0]] += n
mine = sum(n for n, _ in addresses)
print(f"{mine} of {total} samples in {os.path.basename(binary)} ({args.seconds:g} s of `{' '.join(command)}`)")
print()
if elsewhere:
    print("| outside the executable | share of all samples |")
    print("|---|---|")
    for dso, n in elsewhere.most_common(6):
        print(f"| {dso} | {100 * n / total:.1f} % |")
    print()
print("| source file | share of the executable's samples |")
print("|---|---|")
for f, n in by_file.most_common(12):
    print(f"| {f} | {100 * n / mine:.1f} % |")
print()
print("| source line | share |")
print("|---|---|")
for f, n in by_line.most_common(args.lines):
    print(f"| {f} | {100 * n / mine:.1f} % |")

if not args.instructions:
    sys.exit(0)

# The function instance with the most samples: symbols by address, each sample to the last
# symbol at or below it.
symbols = []
for line in subprocess.run(["nm", "-n", binary], capture_output=True, text=True, check=True).stdout.splitlines():
    f = line.split()
    if len(f) == 3 and f[1] in "tTwW":
        symbols.append((int(f[0], 16), f[2]))
starts = [a for a, _ in symbols]
per_address = {a: n for n, a in addresses}
per_symbol = collections.Counter()
for n, a in addresses:
    i = bisect.bisect_right(starts, a) - 1
    if i >= 0:
        per_symbol[symbols[i][1]] += n
hottest, hot_n = per_symbol.most_common(1)[0]
listing = subprocess.run(["objdump", "-d", "--no-show-raw-insn", f"--disassemble={hottest}", binary],
                         capture_output=True, text=True, check=True, timeout=600).stdout
instruction = re.compile(r"^\s+([0-9a-f]+):\s+(\S+)\s*(.*)$")


def kind(op, operands):
    """A coarse class of one x86 instruction, by mnemonic and operands."""
    vector = next((r for r in ("zmm", "ymm") if r in operands), None)
    memory = "(" in operands
    if vector is None and (op.endswith("sd") or op in ("vucomisd", "vcomisd", "ucomisd", "comisd")):
        return "scalar f64" + (" (load/store)" if op in ("vmovsd", "movsd") and memory else "")
    if vector is None:
        if "xmm" in operands and re.search(r"pd$|^vp|^vinsert|^vextract|^vunpck|^vshuf|^vperm|^vblend", op):
            return "xmm packed"
        return "branch" if op.startswith("j") else "integer and other"
    if op in ("vmovapd", "vmovupd", "vmovaps", "vmovups", "vmovdqu", "vmovdqa", "vmovdqu64"):
        if not memory:
            return f"{vector} register move"
        return f"{vector} store" if "(" in operands.split(",")[-1] else f"{vector} load"
    if op.startswith(("vbroadcast", "vpbroadcast")):
        return f"{vector} broadcast"
    if op.startswith(("vblend", "vperm", "vshuf", "vunpck", "vinsert", "vextract")):
        return f"{vector} shuffle or blend"
    if op.startswith("vcmp"):
        return f"{vector} compare"
    if op.startswith(("vsqrt", "vrsqrt", "vdiv")):
        return f"{vector} {op}"
    return f"{vector} arithmetic" + (" (memory operand)" if memory else "")


kinds, counts = collections.Counter(), collections.Counter()
for line in listing.splitlines():
    m = instruction.match(line)
    if m:
        k = kind(m.group(2), m.group(3))
        kinds[k] += per_address.get(int(m.group(1), 16), 0)
        counts[k] += 1
print()
print(f"Hottest function: {100 * hot_n / mine:.1f} % of the samples, {sum(counts.values())} instructions "
      f"(`{hottest}`)")
print()
print("| kind of instruction | share of its samples | instructions |")
print("|---|---|---|")
for k, n in kinds.most_common():
    print(f"| {k} | {100 * n / max(hot_n, 1):.1f} % | {counts[k]} |")
