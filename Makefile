# whirl: make targets. `make demo` is the main job on the embedded default; `make test` is the
# test suite CI runs (.ci/run); `make check` adds formatting and lints.

CARGO ?= cargo
WHIRL := target/release/whirl
OUT ?= out

.PHONY: build demo test check fmt clippy fig8 clean

build:
	$(CARGO) build --release

# The embedded default: the moduli of section 5 beside the paper's, with the Fig. 8 data.
demo: build
	$(WHIRL) moduli --csv $(OUT)/fig8 --png $(OUT)/fig8

fig8: build
	$(WHIRL) moduli --csv $(OUT)/fig8 --png $(OUT)/fig8

test:
	$(CARGO) test

fmt:
	$(CARGO) fmt --check

clippy:
	$(CARGO) clippy --all-targets -- -D warnings

check: fmt clippy test

clean:
	$(CARGO) clean
