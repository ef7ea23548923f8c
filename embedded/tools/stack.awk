# Worst-case stack of a call chain, from -fstack-usage and the disassembly.
#   arm-none-eabi-objdump -d prog.elf | awk -v root=F -f stack.awk a.su b.su -
# Frame of a function: its .su figure (the compiler's, for the bundle's own code)
# or, for library code without .su (newlib libm), the sum of the stack it reserves
# in its body: push/stmdb (4 B per core register), vpush/vstmdb (8 B per d
# register, 4 B per s register) and sub sp, #N. Calls: bl/blx and branches to
# another function's entry (tail calls, counted as calls: an over-estimate).
# Worst case of f = frame(f) + max over callees. Prints "stack N [flags]" and the chain
# ("TAG N [flags]", "TAG_chain ..." with -v tag=TAG).
function nregs(list,    n, i, parts, r, a, b, total, w) {
    gsub(/[{}]/, "", list); n = split(list, parts, /, */); total = 0
    for (i = 1; i <= n; i++) {
        r = parts[i]; w = (r ~ /^d/) ? 8 : 4
        if (r ~ /-/) { split(r, a, "-"); gsub(/[^0-9]/, "", a[1]); gsub(/[^0-9]/, "", a[2]); total += w * (a[2] - a[1] + 1) }
        else total += w
    }
    return total
}
function worst(f,    n, i, list, c, w, best, bc) {
    if (f in memo) return memo[f]
    if (f in onstack) { flags = flags " recursion:" f; return 0 }
    onstack[f] = 1; best = 0; bc = ""
    n = split(calls[f], list, " ")
    for (i = 1; i <= n; i++) { c = list[i]; w = worst(c); if (w > best) { best = w; bc = c } }
    delete onstack[f]
    if (!(f in su) && !(f in asm)) flags = flags " unknown:" f
    if (f in indirect) flags = flags " indirect-call:" f
    if (f in dyn) flags = flags " dynamic:" f
    next_of[f] = bc
    memo[f] = frame(f) + best
    return memo[f]
}
function frame(f) { return (f in su) ? su[f] : asm[f] + 0 }
FILENAME ~ /\.su$/ {
    name = $1; sub(/.*:/, "", name); su[name] = $2
    if ($3 !~ /^static/) dyn[name] = 1
    next
}
/^[0-9a-f]+ <[^>]+>:$/ { cur = $2; gsub(/[<>:]/, "", cur); asm[cur] += 0; next }
cur == "" { next }
/\tpush(\.w)?\t\{/ || /\tstmdb(\.w)?\tsp!, \{/ {
    s = $0; sub(/.*\{/, "{", s); sub(/\}.*/, "}", s); asm[cur] += nregs(s); next
}
/\t(vpush|vstmdb)(\.64|\.32)?\t/ {
    s = $0; sub(/.*\{/, "{", s); sub(/\}.*/, "}", s); asm[cur] += nregs(s); next
}
/\tsub(s|w|\.w)?\tsp, (sp, )?#[0-9]+/ {
    s = $0; sub(/.*#/, "", s); asm[cur] += s + 0; next
}
/\tsub(s|w|\.w)?\tsp, (sp, )?[a-z]/ { dyn[cur] = 1; next }
/\tblx\t(r[0-9]+|ip|sl|fp|lr)$/ || /\tbx\t(r[0-9]+|ip)$/ { indirect[cur] = 1 }
/\tb[a-z]*(\.[nw])?\t[0-9a-f]+ <[^>+]+>/ {
    s = $0; sub(/.*</, "", s); sub(/>.*/, "", s)
    if (s != cur && index(" " calls[cur] " ", " " s " ") == 0) calls[cur] = calls[cur] " " s
}
END {
    if (!(root in asm)) { print "stack 0 root-not-found:" root; exit 1 }
    total = worst(root)
    if (tag == "") tag = "stack"
    print tag, total, flags
    chain = ""; f = root
    while (f != "") { chain = chain (chain == "" ? "" : " > ") f "(" frame(f) ((f in su) ? ",su" : ",asm") ")"; f = next_of[f] }
    print (tag == "stack" ? "chain" : tag "_chain"), chain
}
