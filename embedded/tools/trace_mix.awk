# Instruction mix of one traced call, and a cycle estimate from an instruction-class model.
#   awk -v cfg=m7-O2 -v mark=nhtrack_bench_mark -f trace_mix.awk groups.txt disasm.txt trace.log
# groups.txt: "GROUP SYMBOL" lines (api: nhtrack.c, law: the generated controller,
#   domain: the generated domain function; any other function is counted as "libm").
# disasm.txt: arm-none-eabi-objdump -d of the traced ELF (address -> mnemonic, size).
# trace.log: qemu -singlestep -d exec,nochain: one "Trace" line per executed
#   instruction, the PC second in the brackets. The call is the part between the
#   first and the second execution of the marker function (its own instructions
#   excluded). A "cpu_io_recompile: rewound" line cancels the previous line.
# The model gives cycles per class for the core of cfg (m7: Cortex-M7, m4f:
# Cortex-M4F) with zero-wait-state memory, no dual issue, no stall on a result
# dependency: an ESTIMATE, printed with its assumptions by `make bench`.
function hex(s,    i, n, c) {
    n = 0; s = tolower(s)
    for (i = 1; i <= length(s); i++) { c = index("0123456789abcdef", substr(s, i, 1)); if (c == 0) break; n = n * 16 + c - 1 }
    return n
}
function regs(s,    n, i, p, a, t) {
    gsub(/.*\{|\}.*/, "", s); n = split(s, p, /, */); t = 0
    for (i = 1; i <= n; i++) {
        if (p[i] ~ /-/) { split(p[i], a, "-"); gsub(/[^0-9]/, "", a[1]); gsub(/[^0-9]/, "", a[2]); t += a[2] - a[1] + 1 }
        else t++
    }
    return t
}
function klass(m, ops) {
    if (m ~ /^vdiv\.f64/) return "vdiv.f64"
    if (m ~ /^vsqrt\.f64/) return "vsqrt.f64"
    if (m ~ /^vdiv/) return "vdiv.f32"
    if (m ~ /^vsqrt/) return "vsqrt.f32"
    if (m ~ /^v(n?ml[as]|n?fm[as])/) return "fp mac"
    if (m ~ /^v(ldr|str)/) return "fp load/store"
    if (m ~ /^v(push|pop|ldm|stm)/) return "fp load/store multiple"
    if (m ~ /^v(mul|nmul)\.f64/) return "fp mul.f64"
    if (m ~ /^v[a-z]+\.f64/ || m ~ /^vcvt/) return "fp other.f64/cvt"
    if (m ~ /^v/) return "fp other"
    if (m ~ /^(ldm|pop|stm|push)/) return "load/store multiple"
    if (m ~ /^(ldr|ldrd|str|strd|ldrb|strb|ldrh|strh|ldrsb|ldrsh)/) return "load/store"
    if (m ~ /^(b|bl|blx|bx|cbz|cbnz|tbb|tbh)(\.[nw])?$/ || m ~ /^b(eq|ne|cs|cc|mi|pl|vs|vc|hi|ls|ge|lt|gt|le|hs|lo)(\.[nw])?$/) return "branch"
    if (m ~ /^(mul|mla|mls|smull|umull|smlal|umlal)/) return "multiply"
    if (m ~ /^(sdiv|udiv)/) return "int divide"
    return "alu"
}
# Cycles of one instruction of class k (nreg: registers moved, taken: branch taken).
function cycles(k, nreg, taken, core) {
    if (k == "vdiv.f64" || k == "vsqrt.f64") return core == "m7" ? 30 : 0
    if (k == "vdiv.f32" || k == "vsqrt.f32") return 14
    if (k == "fp mac") return 3
    if (k == "fp mul.f64") return core == "m7" ? 2 : 0
    if (k == "load/store" || k == "fp load/store") return core == "m7" ? 1 : 2
    if (k == "load/store multiple" || k == "fp load/store multiple") return 1 + nreg
    if (k == "branch") return taken ? (core == "m7" ? 2 : 3) : 1
    if (k == "int divide") return 6
    return 1
}
FILENAME == ARGV[1] { group[$2] = $1; next }
FILENAME == ARGV[2] {
    if ($0 ~ /^[0-9a-f]+ <[^>]+>:$/) { fn = $2; gsub(/[<>:]/, "", fn); next }
    if ($0 ~ /^ +[0-9a-f]+:\t/) {
        split($0, fld, "\t"); a = fld[1]; gsub(/[ :]/, "", a); addr = hex(a)
        bytes = fld[2]; gsub(/ +$/, "", bytes); size[addr] = (length(bytes) > 4) ? 4 : 2
        mn[addr] = fld[3]; sub(/ .*/, "", mn[addr]); op[addr] = fld[4]; func[addr] = fn
        if (fn == mark && !(fn in mark_lo)) mark_lo[fn] = addr
    }
    next
}
/^cpu_io_recompile: rewound/ { if (n_lines > 0) n_lines--; next }
/^Trace / {
    s = $0; sub(/^[^\[]*\[[^\/]*\//, "", s); sub(/\/.*/, "", s); pc = hex(s)
    pcs[n_lines++] = pc
}
END {
    if (!(mark in mark_lo)) { print "trace_mix: marker " mark " not in the disassembly"; exit 1 }
    core = cfg ~ /^m7/ ? "m7" : "m4f"
    state = 0; total = 0
    for (i = 0; i < n_lines; i++) {
        pc = pcs[i]; fn = func[pc]
        if (fn == mark) { if (state == 0) state = 1; else if (state == 2) break; continue }
        if (state == 1) state = 2
        if (state != 2) continue
        if (!(pc in mn)) { unknown++; continue }
        k = klass(mn[pc], op[pc])
        nreg = (k ~ /multiple/) ? regs(op[pc]) : 0
        taken = (i + 1 < n_lines) && pcs[i + 1] != pc + size[pc]
        c = cycles(k, nreg, taken, core)
        g = (fn in group) ? group[fn] : "libm"
        total++; by_class[k]++; cyc_class[k] += c; by_group[g]++; cyc += c; by_func[fn]++
        if (k ~ /^v(div|sqrt)/) { split(k, kk, "."); by_group_div[g " " kk[1]]++ }
        if (k == "branch" && taken) taken_n++
    }
    printf "mix %s instructions %d unknown %d\n", cfg, total, unknown + 0
    for (g in by_group) printf "group %s %d\n", g, by_group[g]
    for (k in by_class) printf "class %s|%d|%d\n", k, by_class[k], cyc_class[k]
    for (f in by_func) printf "func %s %d\n", f, by_func[f]
    for (gd in by_group_div) printf "divsqrt %s %d\n", gd, by_group_div[gd]
    printf "taken_branches %d\n", taken_n
    printf "cycles_estimate %s %d\n", core, cyc
}
