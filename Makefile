# whirl: make targets. `make demo` is the main job on the embedded default; `make test` is the
# test suite CI runs (.ci/run); `make check` adds formatting and lints.

CARGO ?= cargo
WHIRL := target/release/whirl
OUT ?= out

STORE ?= whirl-store

.PHONY: build demo test slurm-test check fmt clippy fig8 schemas clean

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

test:
	$(CARGO) test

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
