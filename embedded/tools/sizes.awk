# Flash and RAM from `arm-none-eabi-size -A` of an ELF or object: prints "<tag> flash ram".
# flash = code and constants (.vectors .text .rodata .ARM.* init/fini arrays),
# RAM = .data + .bss (with -ffunction-sections/-fdata-sections: .text.*, .data.* ...);
# debug, comment and attribute sections are ignored.
$1 ~ /^\.(data|bss)(\.|$)/ { ram += $2; next }
$1 ~ /^\.(vectors|text|rodata|ARM\.extab|ARM\.exidx|preinit_array|init_array|fini_array)(\.|$)/ { flash += $2 }
END { print tag, flash + 0, ram + 0 }
