# One row of the README figures table from build/<cfg>/figures.txt.
$1 == "with" { fw = $2; rw = $3 }
$1 == "without" { fo = $2; ro = $3 }
$1 == "objects" { ro_obj = $3 }
$1 == "heap_symbols" { h = $2 }
$1 == "stack" { s = $2; sflag = $3 }
$1 == "stack_validated" { sv = $2; svflag = $3 }
END {
    split(cfg, p, "-")
    t = p[1] == "m7" ? "Cortex-M7 (mps2-an500)" : "Cortex-M4F (mps2-an386)"
    b = p[1] == "m7" ? "double" : "float"
    printf "| %s | %s | -%s | %d B | %d B (library objects: %d B) | %d B%s | %d B%s | %s |\n", t, b, p[2], fw - fo, rw - ro, ro_obj,
        sv, svflag == "" ? "" : " " svflag, s, sflag == "" ? "" : " " sflag,
        h == 0 ? "0 (no malloc/free/_sbrk linked)" : "MALLOC LINKED"
}
