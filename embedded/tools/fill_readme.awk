# Replace the lines between <!-- TAG:begin --> and <!-- TAG:end --> with FILE.
# awk -v tag=TAG -v file=FILE -f fill_readme.awk README.md
$0 == "<!-- " tag ":begin -->" {
    print; while ((getline line < file) > 0) print line; close(file); skip = 1; next
}
$0 == "<!-- " tag ":end -->" { skip = 0 }
!skip { print }
