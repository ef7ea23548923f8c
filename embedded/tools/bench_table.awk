# The instructions-per-step tables of `make bench` from build/bench/<cfg>.txt (arm/bench.c
# under QEMU -icount) and build/bench/<cfg>-mix.txt (tools/trace_mix.awk).
#   awk -f bench_table.awk build/bench/m7-O2.txt build/bench/m7-O2-mix.txt ...
function cfgname(f,    s) { s = f; sub(/.*\//, "", s); sub(/(-mix)?\.txt$/, "", s); return s }
function mmm(c, name,    k) { k = c SUBSEP name; return (k in mean) ? sprintf("%d / %d / %d", mn[k], mean[k], mx[k]) : "-" }
function avg(c, name,    k) { k = c SUBSEP name; return (k in mean) ? sprintf("%d", mean[k]) : "-" }
function target(c) { return c ~ /^m7/ ? "Cortex-M7, double" : "Cortex-M4F, float" }
function opt(c,    p) { split(c, p, "-"); return "-" p[2] }
function dv(c, g, k) { return (c SUBSEP g SUBSEP k) in div ? div[c, g, k] : 0 }
FNR == 1 { c = cfgname(FILENAME); if (!(c in seen)) { seen[c] = 1; order[n++] = c } }
$1 == "bench" { k = c SUBSEP $2; mn[k] = $4 + 0.5; mean[k] = $5 + 0.5; mx[k] = $6 + 0.5; cnt[k] = $3 }
/^# calibration/ { calib[c] = $0 }
/^# random statuses:/ { rs[c] = $0; sub(/^# random statuses: */, "", rs[c]) }
/^# random huge:/ { rh[c] = $4 }
$1 == "mix" { mix_total[c] = $4 }
$1 == "group" { grp[c, $2] = $3 }
$1 == "divsqrt" { div[c, $2, $3] = $4 }
$1 == "cycles_estimate" { cyc[c] = $3 }
END {
    print "Instructions per call (executed instructions, counted under QEMU `-icount shift=7` with"
    print "SysTick; min / mean / max; each figure includes the call itself). The firmware call is"
    print "`nhtrack_step_validated` (parameters validated once, by `nhtrack_configure`);"
    print "`nhtrack_step` validates them on every call:"
    print ""
    print "| target | opt | `nhtrack_step_validated`, paper trajectory | `nhtrack_step_validated`, random in-domain states | `nhtrack_step`, paper | `nhtrack_validate` | generated law | domain function |"
    print "|---|---|---|---|---|---|---|---|"
    for (i = 0; i < n; i++) {
        c = order[i]
        printf "| %s | %s | %s | %s | %s | %s | %s | %s |\n", target(c), opt(c),
            mmm(c, "step_validated_paper"), mmm(c, "step_validated_random"), mmm(c, "step_paper"),
            avg(c, "validate_paper"), avg(c, "law_paper"), avg(c, "domain_paper")
    }
    print ""
    for (i = 0; i < n; i++) {
        c = order[i]
        k = c SUBSEP "step_paper"
        printf "- %s: paper trajectory %d states, random %d states (statuses %s)%s\n", c, cnt[k],
            cnt[c SUBSEP "step_random"], rs[c], (c in rh) ? sprintf("; |tau| > 1e10 at %s of them", rh[c]) : ""
    }
    print ""
    print "One `nhtrack_step_validated` traced instruction by instruction (QEMU `-singlestep -d exec`,"
    print "the paper trajectory's state at t = 10 s), the divisions and square roots it executes"
    print "(law / domain function / API), and the cycles an instruction-class model gives for it."
    print "**The cycles and times are estimates**, not measurements (see below):"
    print ""
    print "| target | opt | instructions | generated law | libm (in the law) | domain function | API wrapper | vdiv (law / domain / API) | vsqrt | est. cycles | est. time |"
    print "|---|---|---|---|---|---|---|---|---|---|---|"
    for (i = 0; i < n; i++) {
        c = order[i]
        if (!(c in mix_total)) continue
        if (c ~ /^m7/) t = sprintf("%.1f us at 216 MHz, %.1f us at 480 MHz", cyc[c] / 216, cyc[c] / 480)
        else t = sprintf("%.1f us at 168 MHz, %.1f us at 80 MHz", cyc[c] / 168, cyc[c] / 80)
        nd = dv(c, "law", "vdiv") + dv(c, "domain", "vdiv") + dv(c, "api", "vdiv") + dv(c, "libm", "vdiv")
        ns = dv(c, "law", "vsqrt") + dv(c, "domain", "vsqrt") + dv(c, "api", "vsqrt") + dv(c, "libm", "vsqrt")
        printf "| %s | %s | %d | %d | %d | %d | %d | %d (%d / %d / %d)%s | %d | %d | %s |\n", target(c), opt(c),
            mix_total[c], grp[c, "law"], grp[c, "libm"], grp[c, "domain"], grp[c, "api"],
            nd, dv(c, "law", "vdiv"), dv(c, "domain", "vdiv"), dv(c, "api", "vdiv"),
            dv(c, "libm", "vdiv") ? sprintf(", libm %d", dv(c, "libm", "vdiv")) : "", ns, cyc[c], t
    }
}
