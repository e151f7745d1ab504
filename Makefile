# whirl: make targets. `make demo` is the main job on the embedded default; `make test` is the
# test suite CI runs (.ci/run); `make check` adds formatting and lints.

CARGO ?= cargo
WHIRL := target/release/whirl
OUT ?= out

STORE ?= whirl-store

.PHONY: build demo test check fmt clippy fig8 precision precision-quick stability stability-quick schemas clean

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

# Error against run time: the paper's scene in steady Stokes on a dt ladder (64^3) and a grid
# ladder (32^3 to 128^3), then the report's precision section (the table, the log-log figure,
# the recommended settings) in $(OUT)/precision. About 20 CPU minutes; the quick variant
# (shorter runs, 4 dt rungs, 3 grids) about 2.
precision: build
	$(WHIRL) --store $(STORE) run studies/precision.toml
	$(WHIRL) --store $(STORE) report studies/precision.toml --out $(OUT)/precision

precision-quick: build
	$(WHIRL) --store $(STORE) run studies/precision-quick.toml
	$(WHIRL) --store $(STORE) report studies/precision-quick.toml --out $(OUT)/precision-quick

# The stability estimate against runs: dt probes across the estimated limit for axis springs of
# 1, 10, 25 and 100 S0 (the paper's scene; the quick variant a small one), then the report's
# stability section in $(OUT)/stability. About a minute; the quick variant seconds.
stability: build
	$(WHIRL) --store $(STORE) run studies/stability.toml
	$(WHIRL) --store $(STORE) report studies/stability.toml --out $(OUT)/stability

stability-quick: build
	$(WHIRL) --store $(STORE) run studies/stability-quick.toml
	$(WHIRL) --store $(STORE) report studies/stability-quick.toml --out $(OUT)/stability-quick

test:
	$(CARGO) test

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
