# whirl: make targets. `make demo` is the main job on the embedded default; `make test` is the
# test suite CI runs (.ci/run); `make check` adds formatting and lints.

CARGO ?= cargo
WHIRL := target/release/whirl
OUT ?= out

STORE ?= whirl-store

# `make paper JOBS=N`: the studies' runs in N whirl processes at once, one solver thread each
# (`whirl run --share` leaves to the others the runs they are computing, goes on with the next
# study, and waits for them where stages below them are left), then one more pass for what they
# left. The solver uses at most 2 threads, so on more cores JOBS > 1 runs more branches at once;
# a bisection, one probe after another, gets the other processes' cores for the probes it may
# need next (either side of the one being run) once no study has anything certain left. JOBS=1
# (the default): one process.
JOBS ?= 1
RUN_STUDY = $(if $(filter-out 1,$(JOBS)),for i in $$(seq $(JOBS)); do $(WHIRL) --store $(STORE) run --share --threads 1 $(1) & done; wait;) \
	$(WHIRL) --store $(STORE) run $(1)

# The runs of studies $(1), then the report of studies $(2) into $(3) also when a run failed (a
# run the guard stopped: the report says where and why), and the runs' exit code if they
# failed, else the report's.
RUN_AND_REPORT = $(call RUN_STUDY,$(1)); runs=$$?; \
	$(WHIRL) --store $(STORE) report $(2) --out $(3); report=$$?; exit $$(( runs ? runs : report ))

.PHONY: build demo test slurm-test check fmt clippy fig8 precision precision-quick stability stability-quick schemas clean paper paper-quick report report-quick \
	table2 table2-quick bistability bistability-quick bistability-three-quarter nonlinear nonlinear-quick pumping pumping-quick \
	convergence convergence-quick

# The reproduction of the paper: full variants (the paper's scene and run length: hours to
# days on two cores, resumable) and quick variants (a few minutes each: the half-length
# filament far from onset, and a three-quarter-length one for the bistability). `make paper`
# runs every full study and writes the report; rerun it after an interruption and it
# continues where it was.
PAPER_STUDIES := studies/moduli.toml studies/table2.toml studies/bistability.toml studies/nonlinear.toml studies/pumping.toml \
	studies/precision.toml studies/stability.toml
QUICK_STUDIES := studies/moduli.toml studies/table2-quick.toml studies/bistability-quick.toml studies/bistability-three-quarter.toml studies/nonlinear-quick.toml studies/pumping-quick.toml \
	studies/precision-quick.toml studies/stability-quick.toml

build:
	$(CARGO) build --release

# The embedded default: the moduli of section 5 beside the paper's (with the Fig. 8 data), then
# the demo study (a twirl warm-up and two bend branches); a second `make demo` reuses it all.
demo: build
	$(WHIRL) moduli --csv $(OUT)/fig8 --png $(OUT)/fig8
	$(WHIRL) --store $(STORE) run studies/demo.toml
	$(WHIRL) --store $(STORE) plan studies/demo.toml
	$(WHIRL) --store $(STORE) show studies/demo.toml outcome

fig8: build
	$(WHIRL) moduli --csv $(OUT)/fig8 --png $(OUT)/fig8
	$(WHIRL) --store $(STORE) run studies/moduli.toml
	$(WHIRL) --store $(STORE) report studies/moduli.toml --out $(OUT)/fig8

# Each study and its report in $(OUT)/<study>. `make convergence`: what the onset depends on
# (beyond the paper; not part of `make paper`), the growth-rate bisection of Table 2 on grids
# 48^3 to 128^3, in a larger box, with softer and stiffer axis springs and other initial bends:
# about a day of one core (the study's header; `whirl submit` runs it on Slurm); the quick
# variant a few minutes.
table2 bistability nonlinear pumping convergence table2-quick bistability-quick bistability-three-quarter nonlinear-quick pumping-quick convergence-quick: build
	$(call RUN_AND_REPORT,studies/$@.toml,studies/$@.toml,$(OUT)/$@)

# The paper's studies' runs in one `whirl run` per process (JOBS of them): each takes what is
# certain in any study before it waits for another's, so both cores stay busy while a
# bisection runs one probe after another. Table 2 first, then the cheap studies, then the long
# ones: an interrupted `make paper` has the most of the report soonest. Its report goes into
# $(PAPER_REPORT), also when a run failed.
PAPER_RUNS := studies/table2.toml studies/precision.toml studies/stability.toml studies/pumping.toml \
	studies/nonlinear.toml studies/bistability.toml
paper: fig8
	$(call RUN_AND_REPORT,$(PAPER_RUNS),$(PAPER_STUDIES),$(PAPER_REPORT))

paper-quick: fig8 table2-quick bistability-quick bistability-three-quarter nonlinear-quick pumping-quick precision-quick stability-quick report-quick

# The report of what the store holds (computes nothing; missing stages say how to run them),
# into docs/results/paper: the published results are the report of a full `make paper`.
PAPER_REPORT ?= docs/results/paper
report: build
	$(WHIRL) --store $(STORE) report $(PAPER_STUDIES) --out $(PAPER_REPORT)

report-quick: build
	$(WHIRL) --store $(STORE) report $(QUICK_STUDIES) --out $(OUT)/report-quick

# Error against run time: the paper's scene in steady Stokes on a dt ladder (64^3) and a grid
# ladder (32^3 to 128^3), then the report's precision section (the table, the log-log figure,
# the recommended settings) in $(OUT)/precision. About 20 CPU minutes; the quick variant
# (shorter runs, 4 dt rungs, 3 grids) about 2.
precision: build
	$(call RUN_AND_REPORT,studies/precision.toml,studies/precision.toml,$(OUT)/precision)

precision-quick: build
	$(call RUN_AND_REPORT,studies/precision-quick.toml,studies/precision-quick.toml,$(OUT)/precision-quick)

# The stability estimate against runs: dt probes across the estimated limit for axis springs of
# 1, 10, 25 and 100 S0 (the paper's scene; the quick variant a small one), then the report's
# stability section in $(OUT)/stability. About a minute; the quick variant seconds.
stability: build
	$(call RUN_AND_REPORT,studies/stability.toml,studies/stability.toml,$(OUT)/stability)

stability-quick: build
	$(call RUN_AND_REPORT,studies/stability-quick.toml,studies/stability-quick.toml,$(OUT)/stability-quick)

# Test parts that skip (the Python readers where they are not installed) append a line to
# WHIRL_SKIP_LOG; each is printed as `test-skip: ...` after the tests, and .ci/run counts them.
test:
	@skips=$$(mktemp); WHIRL_SKIP_LOG=$$skips $(CARGO) test; rc=$$?; \
	sed 's/^/test-skip: /' $$skips; echo "test-skips: $$(wc -l < $$skips)"; rm -f $$skips; exit $$rc

# A real single-node Slurm cluster (installed from Debian's packages if missing, as root):
# `whirl submit` of tests/slurm/study.toml, a time-limit warning, the requeue, digests equal to
# a local run's. The binary is the dev profile's (optimised, see Cargo.toml; `make test` has
# built it). Exit code 77 from the script means Slurm cannot be installed here: skipped.
slurm-test:
	$(CARGO) build
	@WHIRL=$(CURDIR)/target/debug/whirl bash tests/slurm/run.sh; rc=$$?; \
	if [ $$rc -eq 77 ]; then echo "slurm-test: counted as skipped"; exit 0; fi; exit $$rc

# Regenerates schemas/ from the Rust types (a test fails when they drift).
schemas: build
	$(WHIRL) schema --out schemas

fmt:
	$(CARGO) fmt --check

clippy:
	$(CARGO) clippy --all-targets -- -D warnings

check: fmt clippy test

clean:
	$(CARGO) clean
