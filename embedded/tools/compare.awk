# Compare two example outputs: awk -v label=L [-v tol="T" | tol="Ttau Test Tstate"] \
#                                   [-v emit=1 [-v factor=F]] -f compare.awk ref.txt test.txt
# Lines: k tau1 tau2 bhat chat s d theta beta v1 v2 (comment lines start with #;
# in replay output columns 4-5 are bhat_dot, chat_dot).
# For each column group (tau: 2-3, est: 4-5, state: 6-11) the error is
# max |test - ref| over the common lines divided by the group's scale max |ref|
# (for tau1, tau2: the torque scale). Prints one line; with tol (one number, or one
# per group), exits 1 when an error exceeds it, lines differ or only one run
# stopped early. emit=1 prints just the three errors (to be used as a tol), each
# multiplied by `factor` when given.
function absv(x) { return x < 0 ? -x : x }
function group(c) { return c <= 3 ? "tau" : (c <= 5 ? "est" : "state") }
FNR == NR {
    if ($0 ~ /^# stopped/) { ref_stopped = $0 }
    if ($0 ~ /^#/ || NF == 0) next
    nref++
    for (c = 2; c <= 11; c++) {
        ref[$1, c] = $c
        g = group(c); if (absv($c) > scale[g]) scale[g] = absv($c)
    }
    have[$1] = 1
    next
}
{
    if ($0 ~ /^# stopped/) { test_stopped = $0 }
    if ($0 ~ /^#/ || NF == 0) next
    if (!($1 in have)) { extra++; next }
    seen[$1] = 1; ncmp++
    for (c = 2; c <= 11; c++) {
        g = group(c); e = absv($c - ref[$1, c])
        if (e > err[g]) { err[g] = e; at[g] = $1 }
    }
}
END {
    for (k in have) if (!(k in seen)) missing++
    split("tau est state", gs, " ")
    ntol = split(tol, tols, " ")
    if (emit) {
        for (i = 1; i <= 3; i++) {
            r = (scale[gs[i]] > 0) ? err[gs[i]] / scale[gs[i]] : err[gs[i]]
            if (factor != "") r *= factor
            printf("%.17g%s", r, (i < 3) ? " " : "\n")
        }
        exit 0
    }
    sub(/^# /, "", ref_stopped); sub(/^# /, "", test_stopped)
    fail = (missing > 0 || extra > 0 || ncmp == 0 || ref_stopped != test_stopped)
    out = sprintf("%s: %d lines;", label, ncmp)
    for (i = 1; i <= 3; i++) {
        g = gs[i]; r = scale[g] > 0 ? err[g] / scale[g] : err[g]
        if (ntol > 0 && r > (ntol >= i ? tols[i] : tols[1]) + 0) fail = 1
        out = out sprintf(" %s %.3g (scale %.4g, worst at k=%s)", g, r, scale[g], at[g] == "" ? "-" : at[g])
        out = out (i < 3 ? "," : "")
    }
    if (missing > 0 || extra > 0) out = out sprintf("; %d lines missing, %d extra", missing, extra)
    if (ref_stopped != "" && ref_stopped == test_stopped) out = out "; both " ref_stopped
    else {
        if (ref_stopped != "") out = out "; reference " ref_stopped
        if (test_stopped != "") out = out "; test " test_stopped
    }
    if (ntol > 0) out = out sprintf(" -> %s (tol %s)", fail ? "FAIL" : "pass", tol)
    print "- " out
    exit (ntol > 0 && fail) ? 1 : 0
}
