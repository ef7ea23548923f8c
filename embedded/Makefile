# nhtrack embedded bundle: host and Cortex-M builds of the controller, the
# example closed loop, and the checks. GNU make; no Python needed.
#
#   make host      host builds of the example, double and float (build/host/)
#   make arm       Cortex-M7 (double) and Cortex-M4F (float) at -O2 and -Os
#   make figures   flash/RAM/stack/heap of the ARM builds and the float-vs-double
#                  deviation on the host; writes build/figures.md into README.md
#   make check     warnings (gcc, clang), figures, QEMU runs vs host; fails on a
#                  tolerance violation; writes build/check.md into README.md
#   make bench     instructions per nhtrack_step on both targets under QEMU -icount
#                  (min/mean/max, paper trajectory and random in-domain states), the
#                  traced instruction mix and a cycle estimate; writes build/bench.md
#                  into README.md (also run by make check)
#   make run-m7 / run-m4f   run one ARM example under QEMU
#   make fuzz      libFuzzer + ASan + UBSan on the API (fuzz/fuzz_nhtrack.c): the
#                  double, float and h = identity builds, FUZZ_SECONDS each (-j3 runs
#                  them at once); fails on a finding (needs clang and libFuzzer)
#   make sanitize  the example (zoh, rk4, replay; double and float) and the fuzz
#                  target on its seeds and corpus, built with ASan + UBSan by gcc and
#                  clang (each found); fails on any sanitizer report
#   make fuzz-coverage   line/branch coverage of nhtrack.c and the law by the corpus

CC       ?= cc
CLANG    ?= clang
ARM_CC   ?= arm-none-eabi-gcc
ARM_SIZE ?= arm-none-eabi-size
ARM_NM   ?= arm-none-eabi-nm
ARM_OBJDUMP ?= arm-none-eabi-objdump
QEMU     ?= qemu-system-arm
AWK      ?= awk
B        := build

# Strict C99 everywhere. -ffp-contract=off: no fused multiply-add, so the host,
# the targets and the Python reference round every operation alike.
STD      := -std=c99 -pedantic -Wall -Wextra -Werror -ffp-contract=off -I.
# Extra warnings on the hand-written API and example.
API_WARN := -Wconversion -Wshadow -Wstrict-prototypes -Wmissing-prototypes
# The generated files take the strict flags too (derive/c_postprocess.py marks
# CasADi's unused parameters, makes its helpers static and includes each header).
GEN_WARN := -Wmissing-prototypes -Wstrict-prototypes
# The float build must not contain double arithmetic (the API code also gets
# -Wconversion, which includes -Wfloat-conversion; on the generated code clang would
# flag CasADi's float-valued logic `a||b` under it, so only -Wdouble-promotion there).
F32_WARN := -Wdouble-promotion
HOST_OPT ?= -O2
# Extra flags for the generated controller in the ARM builds only (e.g.
# -fno-schedule-insns: what it changes is measured in the repository's
# docs/embedded-cost.md); empty by default.
ARM_GEN_FLAGS ?=
# GCC's Cortex-M4 tuning does not use vmla.f32 (multiply then add, each rounded: not
# fused, so the same values as vmul.f32 + vadd.f32); its Cortex-A8 tuning does, with
# the instruction set still the Cortex-M4's (-mcpu). On the generated float controller
# that executes fewer instructions and fewer estimated cycles per step (measured in the
# repository's docs/embedded-cost.md); `make M4F_GEN_TUNE=` builds without it.
M4F_GEN_TUNE ?= -mtune=cortex-a8

HDRS := nhtrack.h nhtrack_layout.h nhtrack_params.h nhtrack_controller.h nhtrack_controller_f32.h nhtrack_plant.h

# Tolerance of `make check` for the double build on target (relative to the largest
# magnitude of each column group; see README.md). The float build on target is held
# to the deviation of the host float build from the host double build on the same
# run: the law (replay) to that deviation, a closed loop to F32_LOOP_FACTOR times it
# (newlib's and glibc's float libms differ in the last bit, and the closed loop
# amplifies that as much as it amplifies float-vs-double rounding: up to 2.2x seen).
TOL_F64 := 1e-9
F32_LOOP_FACTOR := 4
# One evaluation of the law (replay) on target against the host float build: newlib's
# last-bit differences from glibc are of the order of float-vs-double rounding itself
# (1.22x seen in est after the drive channel's layer gained chat/c_u), hence 2.
F32_REPLAY_FACTOR := 2

# The closed-loop runs (the schemes of runtime.simulate in the path frame, README.md):
# - zoh, the sampled-data loop of a firmware (nhtrack_step once per period): STEPS
#   periods Ts = DT (the paper's 20 s at 1 kHz), every EVERY-th printed;
# - rk4, the continuous-time loop: CT_STEPS RK4 steps of CT_DT (the robust term is
#   stiff: RK4 needs dt < ~48 us here; 20 us as in Scenario.paper()), for 2 s.
# The ARM examples run the zoh loop over the whole 20 s (ARM_STEPS; smooth with the
# sampled-data boundary layer, kappa_ts = 2) and the rk4 loop for ARM_CT_STEPS only:
# the transient's chattering robust term turns last-bit differences between newlib's
# and glibc's libm, and float-vs-double rounding, into jumps: the float build's
# chatter phase departs from the double's at t ~ 27 ms, where chat leaves its lower
# bound and the robust term starts switching at 20 us (README.md). The replay compares the
# law along the whole 20 s zoh trajectory.
STEPS ?= 20000
EVERY ?= 1
DT    ?= 1e-3
CT_DT    ?= 2e-5
CT_STEPS ?= 100000
CT_EVERY ?= 50
ARM_STEPS ?= 20000
ARM_EVERY ?= 10
ARM_CT_STEPS ?= 1250
ARM_CT_EVERY ?= 50

.PHONY: all host arm arm-replay figures bench check warnings run-m7 run-m4f clean \
        fuzz sanitize fuzz-coverage $(foreach b,f64 f32 lin,fuzz-$(b))
all: host

# ---------------------------------------------------------------- host
$(B)/host/f64 $(B)/host/f32 $(B)/warn $(B)/qemu $(B)/bench:
	mkdir -p $@

# Generated files (nhtrack_*.c) get GEN_WARN, hand-written ones API_WARN; the float
# build adds F32_WARN to all but the plant, which is double by design.
src_warn = $(if $(filter nhtrack_%.c,$(1)),$(GEN_WARN),$(API_WARN))
f32_warn = $(call src_warn,$(1)) $(if $(filter nhtrack_plant.c,$(1)),,$(F32_WARN))
$(B)/host/f64/%.o: %.c $(HDRS) | $(B)/host/f64
	$(CC) $(STD) $(HOST_OPT) $(call src_warn,$<) -c $< -o $@
$(B)/host/f32/%.o: %.c $(HDRS) | $(B)/host/f32
	$(CC) $(STD) $(HOST_OPT) -DNHTRACK_SINGLE_PRECISION $(call f32_warn,$<) -c $< -o $@

$(B)/host/f64/example: $(addprefix $(B)/host/f64/,main.o nhtrack.o nhtrack_controller.o nhtrack_plant.o)
	$(CC) $^ -lm -o $@
$(B)/host/f32/example: $(addprefix $(B)/host/f32/,main.o nhtrack.o nhtrack_controller_f32.o nhtrack_plant.o)
	$(CC) $^ -lm -o $@

host: $(B)/host/f64/example $(B)/host/f32/example

# Both compilers, both precisions, every file, the strictest flags that apply.
warnings: | $(B)/warn
	@for cc in $(CC) $(CLANG); do \
	  command -v $$cc >/dev/null 2>&1 || { echo "warnings: $$cc not found, skipped"; continue; }; \
	  for prec in "" "-DNHTRACK_SINGLE_PRECISION"; do \
	    $$cc $(STD) $$prec $(API_WARN) $${prec:+$(F32_WARN)} -c nhtrack.c -o $(B)/warn/a.o && \
	    $$cc $(STD) $$prec $(API_WARN) -c main.c -o $(B)/warn/m.o || exit 1; \
	  done; \
	  $$cc $(STD) $(GEN_WARN) -c nhtrack_controller.c -o $(B)/warn/c.o && \
	  $$cc $(STD) $(GEN_WARN) $(F32_WARN) -c nhtrack_controller_f32.c -o $(B)/warn/f.o && \
	  $$cc $(STD) $(GEN_WARN) -c nhtrack_plant.c -o $(B)/warn/p.o || exit 1; \
	  echo "warnings: $$cc clean (-std=c99 -pedantic -Wall -Wextra -Werror; API: $(API_WARN); float: $(F32_WARN))"; \
	done

# ---------------------------------------------------------------- ARM
m7_CPU   := -mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard
m7_DEFS  :=
m7_CTRL  := nhtrack_controller
m7_BOARD := mps2-an500
m7_SUF   := _f64
m4f_CPU  := -mcpu=cortex-m4 -mthumb -mfpu=fpv4-sp-d16 -mfloat-abi=hard
m4f_DEFS := -DNHTRACK_SINGLE_PRECISION
m4f_CTRL := nhtrack_controller_f32
m4f_BOARD := mps2-an386
m4f_SUF  := _f32
ARM_CONFIGS := m7-O2 m7-Os m4f-O2 m4f-Os
ARM_SECT := -ffunction-sections -fdata-sections -fstack-usage

comma := ,
# -icount shift=7: the virtual clock advances 2^7 ns per executed instruction, so
# SysTick counts instructions (arm/bench.c calibrates the ratio).
QEMU_ICOUNT = timeout 600 $(QEMU) -M $(1) -icount shift=7 -nographic -monitor none -serial none -semihosting-config enable=on,target=native $(2) -kernel $(3)
QEMU_RUN = timeout 600 $(QEMU) -M $(1) -nographic -monitor none -serial none -semihosting-config enable=on,target=native -kernel $(2)

# $(1) = config (m7-O2), $(2) = target (m7), $(3) = optimisation (O2)
define ARM_RULES
$(B)/$(1):
	mkdir -p $$@
$(B)/$(1)/nhtrack.o: nhtrack.c $(HDRS) | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) -c $$< -o $$@
$(B)/$(1)/$($(2)_CTRL).o: $($(2)_CTRL).c $(HDRS) | $(B)/$(1)
	$(ARM_CC) $(STD) $(GEN_WARN) $(if $(filter m4f,$(2)),$(F32_WARN) $(M4F_GEN_TUNE)) $($(2)_CPU) -$(3) $(ARM_SECT) $(ARM_GEN_FLAGS) -c $$< -o $$@
$(B)/$(1)/nhtrack_plant.o: nhtrack_plant.c $(HDRS) | $(B)/$(1)
	$(ARM_CC) $(STD) $(GEN_WARN) $($(2)_CPU) -$(3) $(ARM_SECT) -c $$< -o $$@
$(B)/$(1)/main.o: main.c $(HDRS) | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) '-DNHTRACK_EXAMPLE_MODE="zoh"' -DNHTRACK_EXAMPLE_STEPS=$(ARM_STEPS) -DNHTRACK_EXAMPLE_EVERY=$(ARM_EVERY) -DNHTRACK_EXAMPLE_DT=$(DT) -c $$< -o $$@
$(B)/$(1)/main_ct.o: main.c $(HDRS) | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) '-DNHTRACK_EXAMPLE_MODE="rk4"' -DNHTRACK_EXAMPLE_STEPS=$(ARM_CT_STEPS) -DNHTRACK_EXAMPLE_EVERY=$(ARM_CT_EVERY) -DNHTRACK_EXAMPLE_DT=$(CT_DT) -c $$< -o $$@
$(B)/$(1)/main_replay.o: main.c $(HDRS) $(B)/replay_table.h | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) '-DNHTRACK_EXAMPLE_MODE="replay-zoh"' -DNHTRACK_EXAMPLE_DT=$(DT) '-DNHTRACK_REPLAY_TABLE="$(B)/replay_table.h"' -c $$< -o $$@
$(B)/$(1)/startup.o: arm/startup.c | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) -$(3) $(ARM_SECT) -c $$< -o $$@
$(B)/$(1)/probe.o: arm/probe.c $(HDRS) | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) -c $$< -o $$@
$(B)/$(1)/probe_empty.o: arm/probe.c $(HDRS) | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) -DNHTRACK_PROBE_EMPTY -c $$< -o $$@
$(B)/$(1)/example.elf: $(addprefix $(B)/$(1)/,startup.o main.o nhtrack.o $($(2)_CTRL).o nhtrack_plant.o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=rdimon.specs -T arm/mps2.ld -Wl,--gc-sections $$(filter %.o,$$^) -lm -o $$@
$(B)/$(1)/example-ct.elf: $(addprefix $(B)/$(1)/,startup.o main_ct.o nhtrack.o $($(2)_CTRL).o nhtrack_plant.o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=rdimon.specs -T arm/mps2.ld -Wl,--gc-sections $$(filter %.o,$$^) -lm -o $$@
$(B)/$(1)/replay.elf: $(addprefix $(B)/$(1)/,startup.o main_replay.o nhtrack.o $($(2)_CTRL).o nhtrack_plant.o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=rdimon.specs -T arm/mps2.ld -Wl,--gc-sections $$(filter %.o,$$^) -lm -o $$@
$(B)/$(1)/probe.elf: $(addprefix $(B)/$(1)/,startup.o probe.o nhtrack.o $($(2)_CTRL).o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=nosys.specs -T arm/mps2.ld -Wl,--gc-sections $$(filter %.o,$$^) -lm -o $$@
$(B)/$(1)/probe_nogc.elf: $(addprefix $(B)/$(1)/,startup.o probe.o nhtrack.o $($(2)_CTRL).o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=nosys.specs -T arm/mps2.ld $$(filter %.o,$$^) -lm -o $$@
$(B)/$(1)/probe_empty.elf: $(addprefix $(B)/$(1)/,startup.o probe_empty.o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=nosys.specs -T arm/mps2.ld -Wl,--gc-sections $$(filter %.o,$$^) -lm -o $$@
# One row of the figures table: flash, RAM, static stack, heap.
$(B)/$(1)/figures.txt: $(B)/$(1)/probe.elf $(B)/$(1)/probe_empty.elf $(B)/$(1)/probe_nogc.elf $(B)/$(1)/example.elf tools/sizes.awk tools/stack.awk
	{ $(ARM_SIZE) -A $(B)/$(1)/probe.elf | $(AWK) -v tag=with -f tools/sizes.awk; \
	  $(ARM_SIZE) -A $(B)/$(1)/probe_nogc.elf | $(AWK) -v tag=nogc -f tools/sizes.awk; \
	  $(ARM_SIZE) -A $(B)/$(1)/probe_empty.elf | $(AWK) -v tag=without -f tools/sizes.awk; \
	  $(ARM_SIZE) -A $(B)/$(1)/nhtrack.o $(B)/$(1)/$($(2)_CTRL).o | $(AWK) -v tag=objects -f tools/sizes.awk; \
	  $(ARM_NM) $(B)/$(1)/probe.elf | $(AWK) '$$$$NF ~ /^(_?malloc|free|calloc|realloc|_malloc_r|_free_r|_sbrk|_sbrk_r)$$$$/ { n++ } END { print "heap_symbols", n + 0 }'; \
	  $(ARM_OBJDUMP) -d $(B)/$(1)/probe.elf | $(AWK) -v root=nhtrack_step$($(2)_SUF) -f tools/stack.awk $(B)/$(1)/nhtrack.su $(B)/$(1)/$($(2)_CTRL).su -; \
	  $(ARM_OBJDUMP) -d $(B)/$(1)/probe.elf | $(AWK) -v root=nhtrack_step_validated$($(2)_SUF) -v tag=stack_validated -f tools/stack.awk $(B)/$(1)/nhtrack.su $(B)/$(1)/$($(2)_CTRL).su -; \
	} > $$@
$(B)/$(1)/bench.o: arm/bench.c $(HDRS) $(B)/replay_table.h | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) '-DNHTRACK_REPLAY_TABLE="$(B)/replay_table.h"' -c $$< -o $$@
$(B)/$(1)/trace.o: arm/bench.c $(HDRS) $(B)/replay_table.h | $(B)/$(1)
	$(ARM_CC) $(STD) $(API_WARN) $($(2)_CPU) $($(2)_DEFS) -$(3) $(ARM_SECT) -DNHTRACK_BENCH_TRACE=1 '-DNHTRACK_REPLAY_TABLE="$(B)/replay_table.h"' -c $$< -o $$@
$(B)/$(1)/bench.elf: $(addprefix $(B)/$(1)/,startup.o bench.o nhtrack.o $($(2)_CTRL).o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=rdimon.specs -T arm/mps2.ld -Wl,--gc-sections $$(filter %.o,$$^) -lm -o $$@
$(B)/$(1)/trace.elf: $(addprefix $(B)/$(1)/,startup.o trace.o nhtrack.o $($(2)_CTRL).o) arm/mps2.ld
	$(ARM_CC) $($(2)_CPU) --specs=rdimon.specs -T arm/mps2.ld -Wl,--gc-sections $$(filter %.o,$$^) -lm -o $$@
$(B)/bench/$(1).txt: $(B)/$(1)/bench.elf | $(B)/bench
	$(call QEMU_ICOUNT,$($(2)_BOARD),,$$<) > $$@
$(B)/bench/$(1)-mix.txt: $(B)/$(1)/trace.elf tools/trace_mix.awk | $(B)/bench
	$(call QEMU_ICOUNT,$($(2)_BOARD),-singlestep -d exec$$(comma)nochain -D $(B)/bench/$(1)-trace.log,$$<) > /dev/null
	{ $(ARM_NM) $(B)/$(1)/nhtrack.o | $(AWK) '$$$$2 ~ /^[Tt]$$$$/ { print "api", $$$$3 }'; \
	  $(ARM_NM) $(B)/$(1)/$($(2)_CTRL).o | $(AWK) '$$$$2 ~ /^[Tt]$$$$/ { print ($$$$3 ~ /domain/ ? "domain" : "law"), $$$$3 }'; } > $(B)/bench/$(1)-groups.txt
	$(ARM_OBJDUMP) -d $(B)/$(1)/trace.elf > $(B)/bench/$(1)-disasm.txt
	$(AWK) -v cfg=$(1) -v mark=nhtrack_bench_mark -f tools/trace_mix.awk $(B)/bench/$(1)-groups.txt $(B)/bench/$(1)-disasm.txt $(B)/bench/$(1)-trace.log > $$@
$(B)/qemu/$(1).txt: $(B)/$(1)/example.elf | $(B)/qemu
	$(call QEMU_RUN,$($(2)_BOARD),$$<) > $$@ || [ $$$$? -eq 3 ]
$(B)/qemu/$(1)-ct.txt: $(B)/$(1)/example-ct.elf | $(B)/qemu
	$(call QEMU_RUN,$($(2)_BOARD),$$<) > $$@ || [ $$$$? -eq 3 ]
$(B)/qemu/$(1)-replay.txt: $(B)/$(1)/replay.elf | $(B)/qemu
	$(call QEMU_RUN,$($(2)_BOARD),$$<) > $$@ || [ $$$$? -eq 3 ]
endef
$(foreach c,$(ARM_CONFIGS),$(eval $(call ARM_RULES,$(c),$(word 1,$(subst -, ,$(c))),$(word 2,$(subst -, ,$(c))))))

arm: $(foreach c,$(ARM_CONFIGS),$(B)/$(c)/example.elf $(B)/$(c)/example-ct.elf $(B)/$(c)/probe.elf)
arm-replay: $(foreach c,$(ARM_CONFIGS),$(B)/$(c)/replay.elf)

run-m7: $(B)/m7-O2/example.elf
	$(call QEMU_RUN,$(m7_BOARD),$<)
run-m4f: $(B)/m4f-O2/example.elf
	$(call QEMU_RUN,$(m4f_BOARD),$<)

# ---------------------------------------------------------------- figures
HAVE_ARM  := $(shell command -v $(ARM_CC) >/dev/null 2>&1 && echo yes)
HAVE_QEMU := $(shell command -v $(QEMU) >/dev/null 2>&1 && echo yes)

# Host trajectories (exit code 3: the run ended on a controller status, printed).
# f64/f32: zoh, 20 s; -ct: rk4 at CT_DT; -arm, -arm-ct: the ARM runs' lengths.
$(B)/host/%.txt: $(B)/host/%/example
	$< $(STEPS) $(EVERY) zoh $(DT) > $@ || [ $$? -eq 3 ]
$(B)/host/%-ct.txt: $(B)/host/%/example
	$< $(CT_STEPS) $(CT_EVERY) rk4 $(CT_DT) > $@ || [ $$? -eq 3 ]
$(B)/host/%-arm.txt: $(B)/host/%/example
	$< $(ARM_STEPS) $(ARM_EVERY) zoh $(DT) > $@ || [ $$? -eq 3 ]
$(B)/host/%-arm-ct.txt: $(B)/host/%/example
	$< $(ARM_CT_STEPS) $(ARM_CT_EVERY) rk4 $(CT_DT) > $@ || [ $$? -eq 3 ]
# The law along the double trajectories, on the host and (zoh, from the table) on ARM.
$(B)/host/replay-%.txt: $(B)/host/%/example $(B)/host/f64.txt
	$< 0 1 replay-zoh $(DT) < $(B)/host/f64.txt > $@
$(B)/host/replay-ct-%.txt: $(B)/host/%/example $(B)/host/f64-ct.txt
	$< 0 1 replay < $(B)/host/f64-ct.txt > $@
$(B)/replay_table.h: $(B)/host/f64.txt
	$(AWK) 'BEGIN { print "/* written by make from $(B)/host/f64.txt: k bhat chat s d theta beta v1 v2 */"; \
	  print "static const double replay_table[][9] = {" } \
	  !/^#/ && NF == 11 { printf "    {%s, %s, %s, %s, %s, %s, %s, %s, %s},\n", $$1, $$4, $$5, $$6, $$7, $$8, $$9, $$10, $$11 } \
	  END { print "};" }' $< > $@

FIG_ROWS := $(if $(HAVE_ARM),$(foreach c,$(ARM_CONFIGS),$(B)/$(c)/figures.txt))

$(B)/figures.md: $(addprefix $(B)/host/,f64.txt f32.txt replay-f64.txt replay-f32.txt f64-ct.txt f32-ct.txt replay-ct-f64.txt replay-ct-f32.txt) $(FIG_ROWS) tools/compare.awk tools/figure_row.awk
	{ echo "| target | build | opt | flash (text+rodata) | RAM (data+bss) | stack, worst case: nhtrack_step_validated | nhtrack_step | heap |"; \
	  echo "|---|---|---|---|---|---|---|---|"; \
	  if [ -n "$(HAVE_ARM)" ]; then for c in $(ARM_CONFIGS); do \
	    $(AWK) -v cfg=$$c -f tools/figure_row.awk $(B)/$$c/figures.txt; \
	  done; else echo "| ($(ARM_CC) not found: no ARM rows) | | | | | | | |"; fi; \
	  echo; \
	  if [ -n "$(HAVE_ARM)" ]; then for c in $(ARM_CONFIGS); do \
	    printf -- "- stack chain %s: " $$c; grep '^chain ' $(B)/$$c/figures.txt | cut -d' ' -f2-; done; echo; \
	    for c in $(ARM_CONFIGS); do $(AWK) -v cfg=$$c '$$1 == "with" { w = $$2 } $$1 == "nogc" { n = $$2 } END { printf "- without --gc-sections, %s: %d B more flash (the h = d variant, CasADi'"'"'s metadata functions)\n", cfg, n - w }' $(B)/$$c/figures.txt; done; echo; fi; \
	  echo "Float build vs double build (host), as errors relative to each group's scale:"; \
	  echo; \
	  $(AWK) -v label="law along the double zoh trajectory, Ts = $(DT) s, $(STEPS) periods (replay: tau; bhat_dot, chat_dot; state)" -f tools/compare.awk $(B)/host/replay-f64.txt $(B)/host/replay-f32.txt; \
	  $(AWK) -v label="zoh closed loop, Ts = $(DT) s, $(STEPS) periods (tau; bhat, chat; state)" -f tools/compare.awk $(B)/host/f64.txt $(B)/host/f32.txt; \
	  $(AWK) -v label="law along the double rk4 trajectory, dt = $(CT_DT) s, $(CT_STEPS) steps (replay)" -f tools/compare.awk $(B)/host/replay-ct-f64.txt $(B)/host/replay-ct-f32.txt; \
	  $(AWK) -v label="rk4 closed loop, dt = $(CT_DT) s, $(CT_STEPS) steps" -f tools/compare.awk $(B)/host/f64-ct.txt $(B)/host/f32-ct.txt; \
	} > $@

figures: $(B)/figures.md
	@cat $<
	@$(AWK) -v tag=figures -v file=$< -f tools/fill_readme.awk README.md > README.md.tmp && mv README.md.tmp README.md

# ---------------------------------------------------------------- bench
# Instructions per nhtrack_step on the emulated targets (arm/bench.c under QEMU
# -icount; min/mean/max over the paper trajectory and random in-domain states), one
# step traced instruction by instruction for the mix and the cycle estimate
# (tools/trace_mix.awk); writes build/bench.md into README.md.
BENCH_OUT := $(foreach c,$(ARM_CONFIGS),$(B)/bench/$(c).txt $(B)/bench/$(c)-mix.txt)
$(B)/bench.md: $(BENCH_OUT) tools/bench_table.awk
	$(AWK) -f tools/bench_table.awk $(BENCH_OUT) > $@

bench:
	@test -n "$(HAVE_ARM)" || { echo "bench: $(ARM_CC) not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"; exit 1; }
	@test -n "$(HAVE_QEMU)" || { echo "bench: $(QEMU) not found (apt-get install qemu-system-arm)"; exit 1; }
	@$(MAKE) --no-print-directory $(B)/bench.md
	@cat $(B)/bench.md
	@$(AWK) -v tag=bench -v file=$(B)/bench.md -f tools/fill_readme.awk README.md > README.md.tmp && mv README.md.tmp README.md

# ---------------------------------------------------------------- check
QEMU_OUT := $(foreach c,$(ARM_CONFIGS),$(B)/qemu/$(c).txt $(B)/qemu/$(c)-ct.txt $(B)/qemu/$(c)-replay.txt)

check: warnings figures $(addprefix $(B)/host/,f64-arm.txt f32-arm.txt f64-arm-ct.txt f32-arm-ct.txt)
	@test -n "$(HAVE_ARM)" || { echo "check: $(ARM_CC) not found (apt-get install gcc-arm-none-eabi libnewlib-arm-none-eabi)"; exit 1; }
	@test -n "$(HAVE_QEMU)" || { echo "check: $(QEMU) not found (apt-get install qemu-system-arm)"; exit 1; }
	@$(MAKE) --no-print-directory $(QEMU_OUT)
	@{ tolc=$$($(AWK) -v emit=1 -v factor=$(F32_LOOP_FACTOR) -f tools/compare.awk $(B)/host/f64-arm.txt $(B)/host/f32-arm.txt); \
	  tolk=$$($(AWK) -v emit=1 -v factor=$(F32_LOOP_FACTOR) -f tools/compare.awk $(B)/host/f64-arm-ct.txt $(B)/host/f32-arm-ct.txt); \
	  tolr=$$($(AWK) -v emit=1 -v factor=$(F32_REPLAY_FACTOR) -f tools/compare.awk $(B)/host/replay-f64.txt $(B)/host/replay-f32.txt); \
	  for c in $(ARM_CONFIGS); do \
	    case $$c in m7*) p=f64 tc=$(TOL_F64) tk=$(TOL_F64) tr=$(TOL_F64);; *) p=f32 tc="$$tolc" tk="$$tolk" tr="$$tolr";; esac; \
	    $(AWK) -v label="QEMU $$c vs host $$p, zoh closed loop $(ARM_STEPS) periods of $(DT) s" -v tol="$$tc" -f tools/compare.awk $(B)/host/$$p-arm.txt $(B)/qemu/$$c.txt || echo "FAIL"; \
	    $(AWK) -v label="QEMU $$c vs host $$p, rk4 closed loop $(ARM_CT_STEPS) steps of $(CT_DT) s" -v tol="$$tk" -f tools/compare.awk $(B)/host/$$p-arm-ct.txt $(B)/qemu/$$c-ct.txt || echo "FAIL"; \
	    $(AWK) -v label="QEMU $$c vs host $$p, replay of the host zoh trajectory" -v tol="$$tr" -f tools/compare.awk $(B)/host/replay-$$p.txt $(B)/qemu/$$c-replay.txt || echo "FAIL"; \
	  done; \
	  echo; for c in $(ARM_CONFIGS); do grep -h '^# stack_measured' $(B)/qemu/$$c.txt | sed "s/^# /- $$c: /"; done; \
	} > $(B)/check.md
	@cat $(B)/check.md
	@$(AWK) -v tag=check -v file=$(B)/check.md -f tools/fill_readme.awk README.md > README.md.tmp && mv README.md.tmp README.md
	@echo
	@$(MAKE) --no-print-directory bench
	@! grep -q FAIL $(B)/check.md

# ---------------------------------------------------------------- fuzz, sanitizers
# The fuzz target (fuzz/fuzz_nhtrack.c) checks the contract of nhtrack.h on every
# call and abort()s on a violation; ASan and UBSan (no recovery) make memory errors
# and undefined behaviour findings too. Three builds: double (f64), float (f32) and
# double with h(d) = d (lin). Each keeps its corpus in build/fuzz/<build>/corpus,
# seeded from fuzz/ by fuzz_standalone --seeds, so a rerun continues from there.
FUZZ_SECONDS ?= 60
FUZZ_MAX_LEN ?= 512
FUZZ_ARGS    ?=
FUZZ_BUILDS  := f64 f32 lin
SAN_FLAGS    := -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all
LLVM_COV      ?= llvm-cov
LLVM_PROFDATA ?= llvm-profdata
f64_DEFS :=
f64_CTRL := nhtrack_controller
f32_DEFS := -DNHTRACK_SINGLE_PRECISION
f32_CTRL := nhtrack_controller_f32
lin_DEFS := -DNHTRACK_H_IDENTITY
lin_CTRL := nhtrack_controller
export ASAN_OPTIONS  ?= detect_leaks=1
export UBSAN_OPTIONS ?= print_stacktrace=1:halt_on_error=1

# Probed only by the targets that need them (recursive variables).
HAVE_FUZZ = $(shell printf 'int LLVMFuzzerTestOneInput(const unsigned char *d, unsigned long n) { (void)d; (void)n; return 0; }\n' \
  | $(CLANG) -x c -fsanitize=fuzzer,address,undefined -o /dev/null - >/dev/null 2>&1 && echo yes)
can_sanitize = $(shell printf 'int main(void) { return 0; }\n' \
  | $(1) -x c -fsanitize=address,undefined -o /dev/null - >/dev/null 2>&1 && echo yes)
NEED_FUZZ := clang with libFuzzer and the sanitizer runtimes (apt-get install clang libclang-rt-14-dev, or the libclang-rt-NN-dev of your clang)

GEN_OBJS := nhtrack_controller.o nhtrack_controller_f32.o nhtrack_plant.o

# The generated files in $(1) by compiler $(2) with flags $(3); their objects do not
# depend on the build options, so f64, f32 and lin share them.
define GEN_OBJECTS
$(1)/gen:
	mkdir -p $$@
$(addprefix $(1)/gen/,$(GEN_OBJS)): $(1)/gen/%.o: %.c $(HDRS) | $(1)/gen
	$(2) $(STD) $(GEN_WARN) $(3) -c $$< -o $$@
endef

# The API objects of build $(3) in $(1)/$(3) by compiler $(2) with flags $(4), and
# the fuzz target linked to standalone.c: $(1)/$(3)/fuzz_standalone.
define BUILD_OBJECTS
$(1)/$(3):
	mkdir -p $$@
$(1)/$(3)/fuzz_nhtrack.o: fuzz/fuzz_nhtrack.c fuzz/fuzz_nhtrack.h $(HDRS) | $(1)/$(3)
	$(2) $(STD) $(API_WARN) $($(3)_DEFS) $(4) -c $$< -o $$@
$(1)/$(3)/%.o: %.c $(HDRS) | $(1)/$(3)
	$(2) $(STD) $(API_WARN) $($(3)_DEFS) $(4) -c $$< -o $$@
$(1)/$(3)/standalone.o: fuzz/standalone.c fuzz/fuzz_nhtrack.h $(HDRS) | $(1)/$(3)
	$(2) $(STD) $(API_WARN) $($(3)_DEFS) $(4) -c $$< -o $$@
$(1)/$(3)/fuzz_standalone: $(addprefix $(1)/$(3)/,fuzz_nhtrack.o standalone.o nhtrack.o) $(1)/gen/$($(3)_CTRL).o
	$(2) $(4) $$^ -lm -o $$@
endef

# Sanitizer builds with each host compiler that links ASan + UBSan:
# build/san/<compiler>/<build>/. The fuzz target replays its seeds and, when
# `make fuzz` ran, its whole corpus; the example runs its three schemes (exit 3:
# the run ended on a controller status).
SAN_CCS := $(sort $(CC) $(CLANG))
SAN_WORKING = $(foreach c,$(SAN_CCS),$(if $(call can_sanitize,$(c)),$(c)))
SAN_EXAMPLE_BUILDS := f64 f32
SAN_CT_STEPS ?= 5000
define SAN_RULES
$(B)/san/$(1)/$(2)/example: $(addprefix $(B)/san/$(1)/$(2)/,main.o nhtrack.o) $(addprefix $(B)/san/$(1)/gen/,$($(2)_CTRL).o nhtrack_plant.o)
	$(1) $(SAN_FLAGS) $$^ -lm -o $$@
sanitize-fuzz-$(1)-$(2): $(B)/san/$(1)/$(2)/fuzz_standalone
	@rm -rf $(B)/san/$(1)/$(2)/seeds; mkdir -p $(B)/san/$(1)/$(2)/seeds
	@$$< --seeds $(B)/san/$(1)/$(2)/seeds > /dev/null
	@find $(B)/san/$(1)/$(2)/seeds $(B)/fuzz/$(2)/corpus -type f 2>/dev/null \
	  | xargs $$< > $(B)/san/$(1)/$(2)/fuzz.txt 2>&1 \
	  || { cat $(B)/san/$(1)/$(2)/fuzz.txt; echo "sanitize $(1) $(2): fuzz target FAILED"; exit 1; }
	@$(AWK) '/inputs, no contract violation/ { n += $$$$2 } END { printf "sanitize $(1) $(2): fuzz target clean on %d inputs\n", n }' $(B)/san/$(1)/$(2)/fuzz.txt
sanitize-example-$(1)-$(2): $(B)/san/$(1)/$(2)/example
	@$$< $(STEPS) 1 zoh $(DT) > $(B)/san/$(1)/$(2)/zoh.txt || [ $$$$? -eq 3 ]
	@$$< $(SAN_CT_STEPS) 50 rk4 $(CT_DT) > $(B)/san/$(1)/$(2)/rk4.txt || [ $$$$? -eq 3 ]
	@$$< 0 1 replay-zoh $(DT) < $(B)/san/$(1)/$(2)/zoh.txt > $(B)/san/$(1)/$(2)/replay.txt
	@echo "sanitize $(1) $(2): example clean (zoh $(STEPS) steps, rk4 $(SAN_CT_STEPS) steps, replay)"
endef
$(foreach c,$(SAN_CCS),$(eval $(call GEN_OBJECTS,$(B)/san/$(c),$(c),$(SAN_FLAGS))) \
  $(foreach b,$(FUZZ_BUILDS),$(eval $(call BUILD_OBJECTS,$(B)/san/$(c),$(c),$(b),$(SAN_FLAGS))) \
    $(eval $(call SAN_RULES,$(c),$(b)))))

sanitize:
	@$(eval SAN_RUN := $(SAN_WORKING))
	@test -n "$(SAN_RUN)" || { echo "sanitize: none of $(SAN_CCS) links -fsanitize=address,undefined (apt-get install gcc, or clang libclang-rt-NN-dev)"; exit 1; }
	@$(foreach c,$(filter-out $(SAN_RUN),$(SAN_CCS)),echo "sanitize: $(c) cannot link -fsanitize=address,undefined: skipped";)
	@$(MAKE) --no-print-directory $(foreach c,$(SAN_RUN),$(addprefix sanitize-fuzz-$(c)-,$(FUZZ_BUILDS)) \
	  $(addprefix sanitize-example-$(c)-,$(SAN_EXAMPLE_BUILDS)))

# libFuzzer builds: build/fuzz/<build>/fuzzer (coverage-instrumented objects); the
# seeds are written by the clang sanitizer build of the same fuzz target.
$(eval $(call GEN_OBJECTS,$(B)/fuzz,$(CLANG),$(SAN_FLAGS) -fsanitize=fuzzer-no-link))
define FUZZ_RULES
$(eval $(call BUILD_OBJECTS,$(B)/fuzz,$(CLANG),$(1),$(SAN_FLAGS) -fsanitize=fuzzer-no-link))
$(B)/fuzz/$(1)/corpus:
	mkdir -p $$@
$(B)/fuzz/$(1)/fuzzer: $(addprefix $(B)/fuzz/$(1)/,fuzz_nhtrack.o nhtrack.o) $(B)/fuzz/gen/$($(1)_CTRL).o
	$(CLANG) $(SAN_FLAGS) -fsanitize=fuzzer $$^ -lm -o $$@
fuzz-$(1): $(B)/fuzz/$(1)/fuzzer $(B)/san/$(CLANG)/$(1)/fuzz_standalone | $(B)/fuzz/$(1)/corpus
	@$(B)/san/$(CLANG)/$(1)/fuzz_standalone --seeds $(B)/fuzz/$(1)/corpus > /dev/null
	@echo "fuzz $(1): $(FUZZ_SECONDS) s, corpus $(B)/fuzz/$(1)/corpus"
	@$$< -max_total_time=$(FUZZ_SECONDS) -max_len=$(FUZZ_MAX_LEN) -timeout=10 \
	  -print_final_stats=1 -artifact_prefix=$(B)/fuzz/$(1)/ $(FUZZ_ARGS) $(B)/fuzz/$(1)/corpus \
	  > $(B)/fuzz/$(1)/fuzz.log 2>&1 \
	  || { grep -A60 -m1 'contract violated\|ERROR: \|runtime error' $(B)/fuzz/$(1)/fuzz.log; \
	       echo "fuzz $(1): FINDING (log $(B)/fuzz/$(1)/fuzz.log; replay: $(B)/san/$(CLANG)/$(1)/fuzz_standalone $(B)/fuzz/$(1)/crash-*)"; \
	       exit 1; }
	@$(AWK) -v b=$(1) '/DONE /{ for (i = 1; i <= NF; ++i) if ($$$$i == "cov:") cov = $$$$(i+1); else if ($$$$i == "ft:") ft = $$$$(i+1); else if ($$$$i == "corp:") corp = $$$$(i+1) } \
	  /^stat::number_of_executed_units:/ { n = $$$$2 } /^stat::average_exec_per_sec:/ { r = $$$$2 } \
	  END { printf "fuzz %s: no finding; %s executions (%s/s), coverage %s edges, %s features, corpus %s\n", b, n, r, cov, ft, corp }' \
	  $(B)/fuzz/$(1)/fuzz.log
endef
$(foreach b,$(FUZZ_BUILDS),$(eval $(call FUZZ_RULES,$(b))))

fuzz:
	@test -n "$(HAVE_FUZZ)" || { echo "fuzz: $(CLANG) cannot link -fsanitize=fuzzer: needs $(NEED_FUZZ)"; exit 1; }
	@$(MAKE) --no-print-directory $(addprefix fuzz-,$(FUZZ_BUILDS))

# Source coverage of the f64 corpus (clang's -fprofile-instr-generate).
COV_FLAGS := -O1 -fprofile-instr-generate -fcoverage-mapping
$(eval $(call GEN_OBJECTS,$(B)/cov,$(CLANG),$(COV_FLAGS)))
$(eval $(call BUILD_OBJECTS,$(B)/cov,$(CLANG),f64,$(COV_FLAGS)))
fuzz-coverage: $(B)/cov/f64/fuzz_standalone
	@test -d $(B)/fuzz/f64/corpus || { echo "fuzz-coverage: no corpus yet: run make fuzz"; exit 1; }
	@rm -f $(B)/cov/run-*.profraw
	@find $(B)/fuzz/f64/corpus -type f | LLVM_PROFILE_FILE=$(B)/cov/run-%p.profraw xargs $< > $(B)/cov/run.txt
	@$(LLVM_PROFDATA) merge -o $(B)/cov/corpus.profdata $(B)/cov/run-*.profraw
	@$(LLVM_COV) report $< -instr-profile=$(B)/cov/corpus.profdata -show-functions nhtrack.c nhtrack_controller.c \
	  | grep -E '^(Name|nhtrack_(validate|init|step|evaluate|margin|status)|nhtrack.c:|nhtrack_controller.c:nhtrack_controller_f[02] |File)' \
	  > $(B)/cov/coverage.txt; cat $(B)/cov/coverage.txt

clean:
	rm -rf $(B)
